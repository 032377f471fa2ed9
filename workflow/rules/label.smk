# Stage label (thesis Eq. 3.2-3.4): the perturbation threshold from held-out babbling (once),
# MC-dropout perturbation scores and self-supervised labels per scenario and split, and the
# report of those labels against the simulator's contact truth.


rule label_threshold:
    input:
        ddm="results/models/ddm.safetensors",
        babble="results/data/babble.npz",
    output:
        thresholds="results/labels/thresholds.json",
        thresholds_prov="results/labels/thresholds.json.prov.json",
    log:
        "logs/label_threshold.log",
    benchmark:
        "benchmarks/label_threshold.tsv"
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
        ddm="results/models/ddm.safetensors",
        thresholds="results/labels/thresholds.json",
        data="results/data/{scenario}/{split}.npz",
    output:
        labels="results/labels/{scenario}/{split}.npz",
        labels_prov="results/labels/{scenario}/{split}.npz.prov.json",
    log:
        "logs/label/{scenario}/{split}.log",
    benchmark:
        "benchmarks/label/{scenario}/{split}.tsv"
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
        data=[f"results/data/{sc}/{sp}.npz" for sc, sp in scenario_splits()],
        labels=[f"results/labels/{sc}/{sp}.npz" for sc, sp in scenario_splits()],
    output:
        table=report(
            "results/tables/labels.csv",
            caption="../report/labels.rst",
            category="Deep Dynamics Model",
        ),
        table_prov="results/tables/labels.csv.prov.json",
        figure=report(
            "results/figures/perturbation_score.png",
            caption="../report/perturbation_score.rst",
            category="Deep Dynamics Model",
        ),
        figure_prov="results/figures/perturbation_score.png.prov.json",
    log:
        "logs/label_report.log",
    benchmark:
        "benchmarks/label_report.tsv"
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
