# The human-robot interaction experiment (thesis §4.2, Tables 4.7-4.10, Fig. 4.7, 4.9, 4.11):
# simulated subjects walk up to the moving arm and touch it or feint; leave-subjects-out folds;
# the shared stages (dpm label, train-pam, evaluate) run on the folds' split files unchanged.
# Every rule after hri_folds reads the folds artifact or files made from it only.


include: "hri_common.smk"


rule hri_folds:
    output:
        folds=res("hri/folds.json"),
        folds_prov=res("hri/folds.json.prov.json"),
    log:
        res("logs/hri/folds.log"),
    benchmark:
        res("benchmarks/hri/folds.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        cfg=params_of("hri_folds"),
        seed=config["seed"],
        code=code_hash("hri_folds"),
    shell:
        "dpm hri-folds --params {params.cfg:q} --seed {params.seed} --out {output.folds}"
        " > {log} 2>&1"


rule simulate_hri:
    output:
        data=res("hri/subjects/{subject}.npz"),
        data_prov=res("hri/subjects/{subject}.npz.prov.json"),
    log:
        res("logs/hri/simulate/{subject}.log"),
    benchmark:
        res("benchmarks/hri/simulate/{subject}.tsv")
    wildcard_constraints:
        subject="|".join(HRI_SUBJECTS + HRI_FOLDS[HRI_HELDOUT]),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=params_of("simulate_hri"),
        seed=config["seed"],
        code=code_hash("simulate_hri"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate-hri --params {params.cfg:q} --seed {params.seed}"
        " --subject {wildcards.subject} --out {output.data} > {log} 2>&1"


rule hri_split:
    input:
        folds=res("hri/folds.json"),
        subjects=lambda w: [res(f"hri/subjects/{s}.npz") for s in HRI_FOLDS[w.split]],
    output:
        data=res("hri/data/{split}.npz"),
        data_prov=res("hri/data/{split}.npz.prov.json"),
    log:
        res("logs/hri/split/{split}.log"),
    benchmark:
        res("benchmarks/hri/split/{split}.tsv")
    wildcard_constraints:
        split="|".join(HRI_EVAL_SPLITS),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        cfg=params_of("hri_split"),
        code=code_hash("hri_split"),
    shell:
        "dpm hri-split --params {params.cfg:q} --folds {input.folds} --split {wildcards.split}"
        " --subjects {input.subjects} --out {output.data} > {log} 2>&1"


rule hri_label_threshold:
    input:
        ddm=res("models/ddm.safetensors"),
        babble=res("data/babble.npz"),
    output:
        thresholds=res("hri/labels/thresholds.json"),
        thresholds_prov=res("hri/labels/thresholds.json.prov.json"),
    log:
        res("logs/hri/label_threshold.log"),
    benchmark:
        res("benchmarks/hri/label_threshold.tsv")
    priority: PRIORITY["label"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=hri_params("label_threshold"),
        seed=config["seed"],
        code=code_hash("label_threshold"),
    shell:
        "dpm label-threshold --params {params.cfg:q} --seed {params.seed} --ddm {input.ddm}"
        " --babble {input.babble} --out {output.thresholds} --threads {threads} > {log} 2>&1"


rule hri_label:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("hri/labels/thresholds.json"),
        data=res("hri/data/{split}.npz"),
    output:
        labels=res("hri/labels/{split}.npz"),
        labels_prov=res("hri/labels/{split}.npz.prov.json"),
    log:
        res("logs/hri/label/{split}.log"),
    benchmark:
        res("benchmarks/hri/label/{split}.tsv")
    wildcard_constraints:
        split="|".join(HRI_EVAL_SPLITS),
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


rule hri_train_pam:
    input:
        train_data=res("hri/data/train.npz"),
        train_labels=res("hri/labels/train.npz"),
        val_data=res("hri/data/val.npz"),
        val_labels=res("hri/labels/val.npz"),
    output:
        model=res("hri/models/{config}.safetensors"),
        model_prov=res("hri/models/{config}.safetensors.prov.json"),
    log:
        res("logs/hri/train_pam/{config}.log"),
    benchmark:
        res("benchmarks/hri/train_pam/{config}.tsv")
    wildcard_constraints:
        config="|".join(re.escape(c) for c in hri_configs()),
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=hri_params("train_pam"),
        seed=config["seed"],
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {wildcards.config}"
        " --train-data {input.train_data} --train-labels {input.train_labels}"
        " --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"


rule hri_evaluate:
    input:
        model=res("hri/models/{config}.safetensors"),
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_EVAL_SPLITS],
    output:
        pred=[res(f"hri/predictions/{{config}}/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        pred_prov=[
            res(f"hri/predictions/{{config}}/{sp}.npz.prov.json")
            for sp in HRI_EVAL_SPLITS
        ],
    log:
        res("logs/hri/evaluate/{config}.log"),
    benchmark:
        res("benchmarks/hri/evaluate/{config}.tsv")
    wildcard_constraints:
        config="|".join(re.escape(c) for c in hri_configs()),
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


rule hri_tables:
    input:
        folds=res("hri/folds.json"),
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        predictions=hri_predictions(),
    output:
        **{t: hri_reported(res(f"tables/hri_{t}.csv"), t, "Tables") for t in HRI_TABLES},
        **{f"{t}_prov": res(f"tables/hri_{t}.csv.prov.json") for t in HRI_TABLES},
    log:
        res("logs/hri/tables.log"),
    benchmark:
        res("benchmarks/hri/tables.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=params_of("hri_tables"),
        seed=config["seed"],
        bootstrap=json.dumps(config["evaluate"]["bootstrap"], sort_keys=True),
        code=code_hash("hri_tables"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm hri-tables --params {params.cfg:q} --seed {params.seed}"
        " --bootstrap {params.bootstrap:q} --folds {input.folds} --data {input.data}"
        " --labels {input.labels} --predictions {input.predictions}"
        " --out-dir {params.out_dir} > {log} 2>&1"


rule hri_figures:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_SPLITS],
        predictions=hri_predictions(HRI_SPLITS),
    output:
        **{
            f: hri_reported(res(f"figures/hri_{f}.png"), f, "Figures")
            for f in HRI_FIGURES
        },
        **{f"{f}_prov": res(f"figures/hri_{f}.png.prov.json") for f in HRI_FIGURES},
    log:
        res("logs/hri/figures.log"),
    benchmark:
        res("benchmarks/hri/figures.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=params_of("hri_figures"),
        code=code_hash("hri_figures"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm hri-figures --params {params.cfg:q} --data {input.data} --labels {input.labels}"
        " --predictions {input.predictions} --out-dir {params.out_dir} > {log} 2>&1"
