# Stage simulate (thesis §4.1, Fig. 4.1 / 4.4): episodes of the periodic policy while the
# scenario's bars rotate and hit the arm; depth and grayscale frames, contact truth. The test
# split of each scenario also draws results/figures/scene_{scenario}.png (frames around a hit).
# LP_NUM_THREADS: Mesa llvmpipe starts one render thread per core; one per job thread here
# (same bytes, 10 % less CPU per split, measured).


rule simulate:
    output:
        data=res("data/{scenario}/{split}.npz"),
        data_prov=res("data/{scenario}/{split}.npz.prov.json"),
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
        code=code_hash("simulate"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate --params {params.cfg:q} --seed {params.seed} --scenario {wildcards.scenario}"
        " --split {wildcards.split} --out {output.data} > {log} 2>&1"


rule simulate_test:
    output:
        data=res("data/{scenario}/test.npz"),
        data_prov=res("data/{scenario}/test.npz.prov.json"),
        figure=report(
            res("figures/scene_{scenario}.png"),
            caption="../report/scene.rst",
            category="Simulation",
            subcategory="{scenario}",
        ),
        figure_prov=res("figures/scene_{scenario}.png.prov.json"),
    log:
        res("logs/simulate/{scenario}_test.log"),
    benchmark:
        res("benchmarks/simulate/{scenario}_test.tsv")
    wildcard_constraints:
        scenario="|".join(SCENARIOS),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=lambda wildcards: params_of("simulate", wildcards.scenario),
        seed=config["seed"],
        code=code_hash("simulate"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate --params {params.cfg:q} --seed {params.seed} --scenario {wildcards.scenario}"
        " --split test --out {output.data} --figure {output.figure} > {log} 2>&1"
