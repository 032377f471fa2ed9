# The human-robot interaction experiment (thesis §4.2, Tables 4.7-4.10, Fig. 4.7, 4.9, 4.11):
# simulated subjects walk up to the moving arm and touch it or feint; leave-subjects-out folds;
# the shared stages (dpm label, train-pam, evaluate) run on the folds' split files unchanged.
# Every rule after hri_folds reads the folds artifact or files made from it only.


rule hri_folds:
    output:
        **prov(folds=res("hri/folds.json")),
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
        **prov(data=res("hri/subjects/{subject}.npz")),
    log:
        res("logs/hri/simulate/{subject}.log"),
    benchmark:
        res("benchmarks/hri/simulate/{subject}.tsv")
    wildcard_constraints:
        subject="|".join(PLAN.hri_subjects + HRI_FOLDS["heldout"]),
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
        **prov(data=res("hri/data/{split}.npz")),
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


# The shared stages on the folds' split files, with `hri.label` / `hri.pam` in place of the
# bars' keys (params_of(..., hri=True)).
use rule label_threshold as hri_label_threshold with:
    output:
        **prov(thresholds=res("hri/labels/thresholds.json")),
    log:
        res("logs/hri/label_threshold.log"),
    benchmark:
        res("benchmarks/hri/label_threshold.tsv")
    params:
        cfg=hri_params("label_threshold"),


use rule label as hri_label with:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("hri/labels/thresholds.json"),
        data=res("hri/data/{split}.npz"),
    output:
        **prov(labels=res("hri/labels/{split}.npz")),
    log:
        res("logs/hri/label/{split}.log"),
    benchmark:
        res("benchmarks/hri/label/{split}.tsv")
    wildcard_constraints:
        split="|".join(HRI_EVAL_SPLITS),
    params:
        cfg=hri_params("label"),


use rule train_pam as hri_train_pam with:
    input:
        train_data=res("hri/data/train.npz"),
        train_labels=res("hri/labels/train.npz"),
        val_data=res("hri/data/val.npz"),
        val_labels=res("hri/labels/val.npz"),
    output:
        **prov(model=res("hri/models/{config}.safetensors")),
    log:
        res("logs/hri/train_pam/{config}.log"),
    benchmark:
        res("benchmarks/hri/train_pam/{config}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.hri_configs),
    params:
        cfg=hri_params("train_pam"),
        seed=config["seed"],


use rule evaluate as hri_evaluate with:
    input:
        model=res("hri/models/{config}.safetensors"),
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_EVAL_SPLITS],
    output:
        **prov(
            pred=[
                res(f"hri/predictions/{{config}}/{sp}.npz") for sp in HRI_EVAL_SPLITS
            ]
        ),
    log:
        res("logs/hri/evaluate/{config}.log"),
    benchmark:
        res("benchmarks/hri/evaluate/{config}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.hri_configs),


# The ideal observer (the ceiling, docs/architecture.md): one predictor a horizon on the simulator's privileged state,
# predictions for every split in evaluate's layout, so hri_tables scores it as the models.
rule hri_ceiling:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_EVAL_SPLITS],
    output:
        **prov(
            pred=[
                res(f"hri/predictions/{{ceiling}}/{sp}.npz") for sp in HRI_EVAL_SPLITS
            ]
        ),
    log:
        res("logs/hri/ceiling/{ceiling}.log"),
    benchmark:
        res("benchmarks/hri/ceiling/{ceiling}.tsv")
    wildcard_constraints:
        ceiling=alternatives(HRI_CEILINGS),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=params_of("hri_ceiling"),
        seed=config["seed"],
        code=code_hash("hri_ceiling"),
    shell:
        "dpm hri-ceiling --params {params.cfg:q} --seed {params.seed}"
        " --variant {wildcards.ceiling} --data {input.data} --labels {input.labels}"
        " --out {output.pred} > {log} 2>&1"


# What the camera sees of the cue (the palm before contact), from the simulator.
rule hri_visibility:
    input:
        folds=res("hri/folds.json"),
        subjects=[
            res(f"hri/subjects/{s}.npz")
            for s in PLAN.hri_subjects + HRI_FOLDS["heldout"]
        ],
    output:
        **prov(
            table=reported(
                "tables/hri_visibility.csv",
                HRI_REPORT,
                "Tables",
                caption="hri_visibility",
            )
        ),
    log:
        res("logs/hri/visibility.log"),
    benchmark:
        res("benchmarks/hri/visibility.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        cfg=params_of("hri_visibility"),
        code=code_hash("hri_visibility"),
    shell:
        "dpm hri-visibility --params {params.cfg:q} --folds {input.folds}"
        " --subjects {input.subjects} --out {output.table} > {log} 2>&1"


rule hri_tables:
    input:
        folds=res("hri/folds.json"),
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_EVAL_SPLITS],
        predictions=PLAN.hri_predictions(),
        ceiling=PLAN.hri_ceiling_predictions(),
    output:
        **reported_all(HRI_TABLES, "tables/hri_{}.csv", HRI_REPORT, "Tables"),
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
        " --labels {input.labels} --predictions {input.predictions} {input.ceiling}"
        " --out-dir {params.out_dir} > {log} 2>&1"


rule hri_figures:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in HRI_SPLITS],
        labels=[res(f"hri/labels/{sp}.npz") for sp in HRI_SPLITS],
        predictions=PLAN.hri_predictions(HRI_SPLITS),
    output:
        **reported_all(HRI_FIGURES, "figures/hri_{}.png", HRI_REPORT, "Figures"),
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
