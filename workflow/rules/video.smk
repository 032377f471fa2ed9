# Stage video: one MP4 per test episode of every scenario and per HRI test subject, the camera
# frames with the contact marks and the selected model's p_t+1..p_t+k under them
# (dpm/render/video.py). Nothing else reads them: they are report outputs only.


# One rule per scenario: each scenario declares its own number of test episodes, so each has
# its own list of outputs (video_bar1_cw, video_bar2_cw_ccw, ...).
for _scenario in SCENARIOS:

    rule:
        name:
            f"video_{_scenario}"
        input:
            data=res(f"data/{_scenario}/test.npz"),
            labels=res(f"labels/{_scenario}/test.npz"),
            # every configuration on the primary training scenario's val chooses the model
            predictions=PLAN.predictions(
                pairs=[(TRAINING[0], "val"), (_scenario, "test")]
            ),
        output:
            **prov(videos=videos(PLAN.scenario_videos(_scenario), "video", _scenario)),
        log:
            res(f"logs/video/{_scenario}.log"),
        benchmark:
            res(f"benchmarks/video/{_scenario}.tsv")
        conda:
            "../../envs/dpm.yaml"
        threads: 1
        resources:
            mem_mb=1500,
            runtime=10,
        params:
            cfg=params_of("video"),
            code=code_hash("video"),
        shell:
            "dpm video --params {params.cfg:q} --data {input.data} --labels {input.labels}"
            " --predictions {input.predictions} --out {output.videos} > {log} 2>&1"


rule video_hri:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_SPLITS],
        # the validation subjects choose the model; the test subjects are drawn
        predictions=PLAN.hri_predictions(("val", "test")),
    output:
        **prov(videos=videos(PLAN.hri_videos(), "video_hri", "HRI test subjects")),
    log:
        res("logs/video/hri.log"),
    benchmark:
        res("benchmarks/video/hri.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        cfg=params_of("video"),
        code=code_hash("video"),
    shell:
        "dpm video --hri --params {params.cfg:q} --data {input.data} --labels {input.labels}"
        " --predictions {input.predictions} --out {output.videos} > {log} 2>&1"
