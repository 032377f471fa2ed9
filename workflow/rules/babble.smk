# Stage babble (thesis §3.1, Eq. 3.1, Fig. 3.1-3.2): motor babbling of the obstacle-free arm.


rule babble:
    output:
        **prov(
            data=res("data/babble.npz"),
            coverage=reported("figures/babble_coverage.png", "Motor babbling"),
            end_effector=reported("figures/babble_end_effector.png", "Motor babbling"),
        ),
    log:
        res("logs/babble.log"),
    benchmark:
        res("benchmarks/babble.tsv")
    priority: PRIORITY["babble"]
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=30,
    params:
        cfg=params_of("babble"),
        seed=config["seed"],
        code=code_hash("babble"),
    shell:
        "dpm babble --params {params.cfg:q} --seed {params.seed} --out {output.data}"
        " --fig-coverage {output.coverage} --fig-end-effector {output.end_effector} > {log} 2>&1"
