# Stage video: one MP4 per test episode of every scenario and per HRI test subject, the camera
# frames with the contact marks and the selected model's p_t+1..p_t+k under them
# (dpm/render/video.py). Nothing else reads them: they are report outputs only.


# One rule per scenario and one for the HRI test subjects (`dpm video --hri`): each scenario
# declares its own number of test episodes, so each has its own list of outputs
# (video_bar1_cw, video_bar2_cw_ccw, ..., video_hri).
for _name in [*SCENARIOS, "hri"]:
    _hri = _name == "hri"

    rule:
        name:
            f"video_{_name}"
        input:
            **PLAN.video_inputs(_name),
        output:
            **prov(
                videos=videos(
                    PLAN.videos(_name),
                    "video_hri" if _hri else "video",
                    "HRI test subjects" if _hri else _name,
                )
            ),
        log:
            res(f"logs/video/{_name}.log"),
        benchmark:
            res(f"benchmarks/video/{_name}.tsv")
        conda:
            "../../envs/dpm.yaml"
        threads: 1
        resources:
            mem_mb=1500,
            runtime=10,
        params:
            cfg=params_of("video"),
            hri=" --hri" if _hri else "",
            code=code_hash("video"),
        shell:
            "dpm video{params.hri} --params {params.cfg:q} --data {input.data}"
            " --labels {input.labels} --predictions {input.predictions} --out {output.videos}"
            " > {log} 2>&1"
