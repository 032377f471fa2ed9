# Stage label (thesis Eq. 3.2-3.4): the perturbation threshold from held-out babbling (once),
# MC-dropout perturbation scores and self-supervised labels per scenario and split, and the
# report of those labels against the simulator's contact truth.


rule label_threshold:
    input:
        ddm=res("models/ddm.safetensors"),
        babble=res("data/babble.npz"),
    output:
        **prov(thresholds=res("labels/thresholds.json")),
    log:
        res("logs/label_threshold.log"),
    benchmark:
        res("benchmarks/label_threshold.tsv")
    priority: PRIORITY["label"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=params_of("label_threshold"),
        seed=config["seed"],
        code=code_hash("label_threshold"),
    shell:
        "dpm label-threshold --params {params.cfg:q} --seed {params.seed} --ddm {input.ddm}"
        " --babble {input.babble} --out {output.thresholds} --threads {threads} > {log} 2>&1"


rule label:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("labels/thresholds.json"),
        data=res("data/{scenario}/{split}.npz"),
    output:
        **prov(labels=res("labels/{scenario}/{split}.npz")),
    log:
        res("logs/label/{scenario}/{split}.log"),
    benchmark:
        res("benchmarks/label/{scenario}/{split}.tsv")
    priority: PRIORITY["label"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        cfg=params_of("label"),
        seed=config["seed"],
        code=code_hash("label"),
    shell:
        "dpm label --params {params.cfg:q} --seed {params.seed} --ddm {input.ddm}"
        " --thresholds {input.thresholds} --data {input.data} --out {output.labels}"
        " --threads {threads} > {log} 2>&1"


rule label_report:
    input:
        data=[res(f"data/{sc}/{sp}.npz") for sc, sp in PLAN.scenario_splits],
        labels=[res(f"labels/{sc}/{sp}.npz") for sc, sp in PLAN.scenario_splits],
    output:
        **prov(
            table=reported("tables/labels.csv", "Deep Dynamics Model"),
            figure=reported("figures/perturbation_score.png", "Deep Dynamics Model"),
        ),
    log:
        res("logs/label_report.log"),
    benchmark:
        res("benchmarks/label_report.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=params_of("label_report"),
        code=code_hash("label_report"),
    shell:
        "dpm label-report --params {params.cfg:q} --data {input.data}"
        " --labels {input.labels} --table {output.table} --figure {output.figure} > {log} 2>&1"
