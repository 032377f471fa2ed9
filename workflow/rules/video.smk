# Stage video: one MP4 per test episode of every scenario and per HRI test subject, the camera
# frames with the contact marks and the selected model's p_t+1..p_t+k under them
# (dpm/render/video.py). Nothing else reads them: they are report outputs only.


include: "video_common.smk"


rule video:
    input:
        data="results/data/{scenario}/test.npz",
        labels="results/labels/{scenario}/test.npz",
        # every configuration on bar1_cw val chooses the model; the chosen one is drawn
        predictions=lambda w: predictions(
            pairs=[(TRAIN_SCENARIO, "val"), (w.scenario, "test")]
        ),
    output:
        videos=videos(
            scenario_videos("{scenario}"), "../report/video.rst", "{scenario}"
        ),
        videos_prov=[f"{v}.prov.json" for v in scenario_videos("{scenario}")],
    log:
        "logs/video/{scenario}.log",
    benchmark:
        "benchmarks/video/{scenario}.tsv"
    wildcard_constraints:
        scenario="|".join(SCENARIOS),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        cfg=section("evaluate"),
        code=code_hash("video"),
    shell:
        "dpm video --params {params.cfg:q} --data {input.data} --labels {input.labels}"
        " --predictions {input.predictions} --out {output.videos} > {log} 2>&1"


rule video_hri:
    input:
        data=[f"results/hri/data/{sp}.npz" for sp in HRI_SPLITS],
        labels=[f"results/hri/labels/{sp}.npz" for sp in HRI_SPLITS],
        # the validation subjects choose the model; the test subjects are drawn
        predictions=[
            f"results/hri/predictions/{c}/{sp}.npz"
            for c in hri_configs()
            for sp in ("val", "test")
        ],
    output:
        videos=videos(hri_videos(), "../report/video_hri.rst", "HRI test subjects"),
        videos_prov=[f"{v}.prov.json" for v in hri_videos()],
    log:
        "logs/video/hri.log",
    benchmark:
        "benchmarks/video/hri.tsv"
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        cfg=section("evaluate"),
        code=code_hash("video"),
    shell:
        "dpm video --hri --params {params.cfg:q} --data {input.data} --labels {input.labels}"
        " --predictions {input.predictions} --out {output.videos} > {log} 2>&1"
