# Stage simulate (thesis §4.1, Fig. 4.1 / 4.4): episodes of the periodic policy while the
# scenario's bars rotate and hit the arm; depth and grayscale frames, contact truth. The test
# split of each scenario also draws results/figures/scene_{scenario}.png (frames around a hit).
# LP_NUM_THREADS: Mesa llvmpipe starts one render thread per core; one per job thread here
# (same bytes, 10 % less CPU per split, measured).


rule simulate:
    output:
        **prov(data=res("data/{scenario}/{split}.npz")),
    log:
        res("logs/simulate/{scenario}_{split}.log"),
    benchmark:
        res("benchmarks/simulate/{scenario}_{split}.tsv")
    wildcard_constraints:
        scenario="|".join(SCENARIOS),
        split="train|val",
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=lambda wildcards: params_of("simulate", wildcards.scenario),
        seed=config["seed"],
        split=lambda wildcards: wildcards.split,
        figure="",  # simulate_test: ' --figure PATH'
        code=code_hash("simulate"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate --params {params.cfg:q} --seed {params.seed}"
        " --scenario {wildcards.scenario} --split {params.split} --out {output.data}{params.figure}"
        " > {log} 2>&1"


use rule simulate as simulate_test with:
    output:
        **prov(
            data=res("data/{scenario}/test.npz"),
            figure=reported(
                "figures/scene_{scenario}.png",
                "Simulation",
                "{scenario}",
                caption="scene",
            ),
        ),
    log:
        res("logs/simulate/{scenario}_test.log"),
    benchmark:
        res("benchmarks/simulate/{scenario}_test.tsv")
    wildcard_constraints:
        scenario="|".join(SCENARIOS),
    params:
        split="test",
        figure=lambda wildcards, output: f" --figure {output.figure}",
