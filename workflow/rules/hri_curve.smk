# The HRI learning curve over people and minutes (dpm/hri/curve.py, config hri.curve): models
# trained on growing sets of training subjects and on longer sessions, all scored on the folds'
# own validation and test subjects. Built on request: tables/hri_curve.csv, figures/hri_curve.png
# (configs/hri_thesis.yaml: at the thesis' size). The params are curve_stage_params', which
# `dpm audit` checks the sidecars against: simulate_hri's with the extra subjects counted and the
# curve's session length, the HRI training's with the epochs that show a model hri.curve.samples.


use rule simulate_hri as hri_curve_simulate with:
    output:
        **prov(data=res("hri/curve/subjects/{subject}.npz")),
    log:
        res("logs/hri/curve/simulate/{subject}.log"),
    benchmark:
        res("benchmarks/hri/curve/simulate/{subject}.tsv")
    wildcard_constraints:
        subject="|".join(PLAN.curve_extra) or "^$",
    params:
        cfg=curve_params("simulate_hri"),


rule hri_curve_split:
    input:
        folds=res("hri/folds.json"),
        subjects=lambda w: PLAN.curve_sessions(w.point),
    output:
        **prov(data=res("hri/curve/data/{point}.npz")),
    log:
        res("logs/hri/curve/split/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/split/{point}.tsv")
    wildcard_constraints:
        point="|".join(PLAN.curve_points),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        cfg=params_of("hri_curve_split"),
        steps=lambda w: PLAN.curve_points[w.point][1],
        code=code_hash("hri_curve_split"),
    shell:
        "dpm hri-curve-split --params {params.cfg:q} --folds {input.folds}"
        " --steps {params.steps} --subjects {input.subjects} --out {output.data} > {log} 2>&1"


use rule hri_label as hri_curve_label with:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("hri/labels/thresholds.json"),
        data=res("hri/curve/data/{point}.npz"),
    output:
        **prov(labels=res("hri/curve/labels/{point}.npz")),
    log:
        res("logs/hri/curve/label/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/label/{point}.tsv")
    wildcard_constraints:
        point="|".join(PLAN.curve_points),


use rule hri_train_pam as hri_curve_train_pam with:
    input:
        train_data=res("hri/curve/data/{point}.npz"),
        train_labels=res("hri/curve/labels/{point}.npz"),
        val_data=res("hri/data/val.npz"),
        val_labels=res("hri/labels/val.npz"),
    output:
        **prov(model=res("hri/curve/models/{config}/{point}.safetensors")),
    log:
        res("logs/hri/curve/train_pam/{config}/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/train_pam/{config}/{point}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.curve_configs),
        point="|".join(PLAN.curve_points),
    params:
        cfg=lambda w: curve_params("train_pam", PLAN.curve_points[w.point]),


use rule evaluate as hri_curve_evaluate with:
    input:
        model=res("hri/curve/models/{config}/{point}.safetensors"),
        data=[res(f"hri/data/{sp}.npz") for sp in CURVE_SCORED],
        labels=[res(f"hri/labels/{sp}.npz") for sp in CURVE_SCORED],
    output:
        **prov(
            pred=[
                res(f"hri/curve/predictions/{{config}}/{{point}}/{sp}.npz")
                for sp in CURVE_SCORED
            ]
        ),
    log:
        res("logs/hri/curve/evaluate/{config}/{point}.log"),
    benchmark:
        res("benchmarks/hri/curve/evaluate/{config}/{point}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.curve_configs),
        point="|".join(PLAN.curve_points),


rule hri_curve:
    input:
        data=[res(f"hri/data/{sp}.npz") for sp in CURVE_SCORED],
        labels=[res(f"hri/labels/{sp}.npz") for sp in CURVE_SCORED],
        models=[
            res(f"hri/curve/models/{c}/{p}.safetensors")
            for c in PLAN.curve_configs
            for p in PLAN.curve_points
        ],
        predictions=PLAN.curve_predictions(),
    output:
        **prov(
            table=reported("tables/hri_curve.csv", HRI_REPORT, "Tables"),
            figure=reported(
                "figures/hri_curve.png",
                HRI_REPORT,
                "Figures",
                caption="hri_curve_figure",
            ),
        ),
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
