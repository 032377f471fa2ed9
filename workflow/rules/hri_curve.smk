# The HRI learning curve over people and minutes (dpm/hri/curve.py, config hri.curve): models
# trained on growing sets of training subjects and on longer sessions, all scored on the folds'
# own validation and test subjects. Built on request: tables/hri_curve.csv, figures/hri_curve.png
# (configs/hri_thesis.yaml: at the thesis' size).


include: "hri_curve_common.smk"


rule hri_curve_simulate:
    output:
        data=res("hri/curve/subjects/{subject}.npz"),
        data_prov=res("hri/curve/subjects/{subject}.npz.prov.json"),
    log:
        res("logs/hri/curve/simulate/{subject}.log"),
    benchmark:
        res("benchmarks/hri/curve/simulate/{subject}.tsv")
    wildcard_constraints:
        subject="|".join(HRI_CURVE_EXTRA) or "^$",
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=curve_simulate_params(),
        seed=config["seed"],
        code=code_hash("simulate_hri"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate-hri --params {params.cfg:q} --seed {params.seed}"
        " --subject {wildcards.subject} --out {output.data} > {log} 2>&1"


rule hri_curve_split:
    input:
        folds=res("hri/folds.json"),
        subjects=curve_sessions,
    output:
        data=res("hri/curve/data/{point}.npz"),
        data_prov=res("hri/curve/data/{point}.npz.prov.json"),
    log:
        res("logs/hri/curve/split/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/split/{point}.tsv")
    wildcard_constraints:
        point="|".join(HRI_CURVE_POINTS),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        cfg=params_of("hri_curve_split"),
        steps=lambda w: HRI_CURVE_POINTS[w.point][1],
        code=code_hash("hri_curve_split"),
    shell:
        "dpm hri-curve-split --params {params.cfg:q} --folds {input.folds}"
        " --steps {params.steps} --subjects {input.subjects} --out {output.data} > {log} 2>&1"


rule hri_curve_label:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("hri/labels/thresholds.json"),
        data=res("hri/curve/data/{point}.npz"),
    output:
        labels=res("hri/curve/labels/{point}.npz"),
        labels_prov=res("hri/curve/labels/{point}.npz.prov.json"),
    log:
        res("logs/hri/curve/label/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/label/{point}.tsv")
    wildcard_constraints:
        point="|".join(HRI_CURVE_POINTS),
    priority: PRIORITY["label"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        cfg=hri_params("label"),
        seed=config["seed"],
        code=code_hash("label"),
    shell:
        "dpm label --params {params.cfg:q} --seed {params.seed} --ddm {input.ddm}"
        " --thresholds {input.thresholds} --data {input.data} --out {output.labels}"
        " --threads {threads} > {log} 2>&1"


rule hri_curve_train_pam:
    input:
        train_data=res("hri/curve/data/{point}.npz"),
        train_labels=res("hri/curve/labels/{point}.npz"),
        val_data=res("hri/data/val.npz"),
        val_labels=res("hri/labels/val.npz"),
    output:
        model=res("hri/curve/models/{config}/{point}.safetensors"),
        model_prov=res("hri/curve/models/{config}/{point}.safetensors.prov.json"),
    log:
        res("logs/hri/curve/train_pam/{config}/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/train_pam/{config}/{point}.tsv")
    wildcard_constraints:
        config="|".join(re.escape(c) for c in HRI_CURVE["configs"]),
        point="|".join(HRI_CURVE_POINTS),
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=curve_train_params,
        seed=config["seed"],
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {wildcards.config}"
        " --train-data {input.train_data} --train-labels {input.train_labels}"
        " --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"


rule hri_curve_evaluate:
    input:
        model=res("hri/curve/models/{config}/{point}.safetensors"),
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_CURVE_SCORED],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_CURVE_SCORED],
    output:
        pred=[
            res(f"hri/curve/predictions/{{config}}/{{point}}/{sp}.npz")
            for sp in HRI_CURVE_SCORED
        ],
        pred_prov=[
            res(f"hri/curve/predictions/{{config}}/{{point}}/{sp}.npz.prov.json")
            for sp in HRI_CURVE_SCORED
        ],
    log:
        res("logs/hri/curve/evaluate/{config}/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/evaluate/{config}/{point}.tsv")
    wildcard_constraints:
        config="|".join(re.escape(c) for c in HRI_CURVE["configs"]),
        point="|".join(HRI_CURVE_POINTS),
    priority: PRIORITY["evaluate"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=30,
    params:
        cfg=params_of("evaluate"),
        code=code_hash("evaluate"),
    shell:
        "dpm evaluate --params {params.cfg:q} --model {input.model} --data {input.data}"
        " --labels {input.labels} --out {output.pred} --threads {threads} > {log} 2>&1"


rule hri_curve:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_CURVE_SCORED],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_CURVE_SCORED],
        models=[
            res(f"hri/curve/models/{c}/{p}.safetensors")
            for c in HRI_CURVE["configs"]
            for p in HRI_CURVE_POINTS
        ],
        predictions=curve_predictions(),
    output:
        table=hri_reported(res("tables/hri_curve.csv"), "curve", "Tables"),
        table_prov=res("tables/hri_curve.csv.prov.json"),
        figure=hri_reported(res("figures/hri_curve.png"), "curve_figure", "Figures"),
        figure_prov=res("figures/hri_curve.png.prov.json"),
    log:
        res("logs/hri/curve/curve.log"),
    benchmark:
        res("benchmarks/hri/curve/curve.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=params_of("hri_curve"),
        seed=config["seed"],
        bootstrap=json.dumps(config["evaluate"]["bootstrap"], sort_keys=True),
        code=code_hash("hri_curve"),
    shell:
        "dpm hri-curve --params {params.cfg:q} --seed {params.seed}"
        " --bootstrap {params.bootstrap:q} --data {input.data} --labels {input.labels}"
        " --models {input.models} --predictions {input.predictions}"
        " --out-table {output.table} --out-figure {output.figure} > {log} 2>&1"
