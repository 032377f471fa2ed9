# Stage train_ddm (thesis §3.1): grid search of the Deep Dynamics Model on motor babbling.


rule train_ddm:
    input:
        babble=res("data/babble.npz"),
    output:
        **prov(
            model=res("models/ddm.safetensors"),
            grid=reported("tables/ddm_grid.csv", "Deep Dynamics Model"),
        ),
    log:
        res("logs/train_ddm.log"),
    benchmark:
        res("benchmarks/train_ddm.tsv")
    priority: PRIORITY["train_ddm"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=60,
    params:
        cfg=params_of("train_ddm"),
        seed=config["seed"],
        code=code_hash("train_ddm"),
    shell:
        "dpm train-ddm --params {params.cfg:q} --seed {params.seed} --babble {input.babble}"
        " --out {output.model} --grid-table {output.grid} --threads {threads} > {log} 2>&1"
