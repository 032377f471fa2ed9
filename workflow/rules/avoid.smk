# The closed loop (thesis ch. 5, future work; dpm/avoid): varied episodes of its training
# scenarios (avoid.train_scenarios, absent: avoid.scenario; the task interrupted by the
# controller's maneuvers) and counterfactual branches (every candidate rolled out at random
# steps: avoid.branches), labelled by the bars' DDM, train the closed loop's PAMs (vision, sa,
# plan; each with its overlay avoid.pam.<role>); each controller then runs closed-loop
# episodes, tau swept on avoid.scenario's validation, and is scored on the test scenarios
# against the uncontrolled arm on the same bars: tables/avoid.csv, figures/avoid_tradeoff.png.
# The params are avoid_stage_params', which `dpm audit` checks the sidecars against.


use rule simulate as avoid_simulate with:
    output:
        **prov(data=res("avoid/data/{scenario}/{split}.npz")),
    log:
        res("logs/avoid/simulate/{scenario}_{split}.log"),
    benchmark:
        res("benchmarks/avoid/simulate/{scenario}_{split}.tsv")
    wildcard_constraints:
        scenario=alternatives(dict.fromkeys([AVOID_SCENARIO, *AVOID_TRAIN])),
        split="train|val|test",
    params:
        cfg=lambda wildcards: avoid_params("simulate", wildcards.scenario),


rule avoid_branch:
    output:
        **prov(data=res("avoid/data/{scenario}/branches.npz")),
    log:
        res("logs/avoid/branch/{scenario}.log"),
    benchmark:
        res("benchmarks/avoid/branch/{scenario}.tsv")
    wildcard_constraints:
        scenario=alternatives(AVOID_TRAIN),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=lambda wildcards: avoid_params("avoid_branch", wildcards.scenario),
        seed=config["seed"],
        code=code_hash("avoid_branch"),
        flags="",
    shell:
        "LP_NUM_THREADS={threads} dpm avoid-branch --params {params.cfg:q} --seed {params.seed}"
        " --scenario {wildcards.scenario}{params.flags} --out {output.data} > {log} 2>&1"


# A DAgger-style round r (avoid.dagger): the branches of round r-1's plan controller, at the tau
# its validation chose, driving the arm (dpm/avoid/branches.py)
use rule avoid_branch as avoid_branch_round with:
    input:
        model=lambda wildcards: PLAN.avoid_round(int(wildcards.round) - 1, "model"),
        choice=lambda wildcards: PLAN.avoid_round(int(wildcards.round) - 1, "choice"),
    output:
        **prov(data=res("avoid/data/{scenario}/branches-r{round}.npz")),
    log:
        res("logs/avoid/branch/{scenario}_r{round}.log"),
    benchmark:
        res("benchmarks/avoid/branch/{scenario}_r{round}.tsv")
    wildcard_constraints:
        scenario=alternatives(AVOID_TRAIN),
        round=r"[1-9]\d*",
    params:
        cfg=lambda wildcards: avoid_params("avoid_branch", wildcards.scenario, "dagger"),
        seed=config["seed"],
        code=code_hash("avoid_branch"),
        flags=lambda wildcards, input: f" --model {input.model} --choice {input.choice}",


use rule label as avoid_label with:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("labels/thresholds.json"),
        data=res("avoid/data/{scenario}/{split}.npz"),
    output:
        **prov(labels=res("avoid/labels/{scenario}/{split}.npz")),
    log:
        res("logs/avoid/label/{scenario}_{split}.log"),
    benchmark:
        res("benchmarks/avoid/label/{scenario}_{split}.tsv")
    params:
        cfg=avoid_params("label"),


use rule train_pam as avoid_train_pam with:
    input:
        unpack(lambda wildcards: PLAN.avoid_pam_inputs(wildcards.role)),
        train_data=PLAN.avoid_training("train"),
        train_labels=PLAN.avoid_training("train", "labels"),
        val_data=PLAN.avoid_training("val"),
        val_labels=PLAN.avoid_training("val", "labels"),
    output:
        **prov(model=res("avoid/models/{role}.safetensors")),
    log:
        res("logs/avoid/train_pam/{role}.log"),
    benchmark:
        res("benchmarks/avoid/train_pam/{role}.tsv")
    wildcard_constraints:
        role="|".join(PLAN.avoid_used + PLAN.avoid_round_models) or "^$",
    params:
        cfg=lambda wildcards: avoid_params("train_pam", role=wildcards.role),
        seed=config["seed"],
        name=lambda wildcards: AVOID["models"][round_base(wildcards.role)],
        more=lambda wildcards, input: train_flags(input),


use rule evaluate as avoid_evaluate with:
    input:
        model=lambda wildcards: PLAN.avoid_model(wildcards.model),
        data=[res(f"avoid/data/{AVOID_SCENARIO}/{sp}.npz") for sp in AVOID_SPLITS],
        labels=[res(f"avoid/labels/{AVOID_SCENARIO}/{sp}.npz") for sp in AVOID_SPLITS],
    output:
        **prov(
            pred=[
                res(f"avoid/predictions/{{model}}/{AVOID_SCENARIO}/{sp}.npz")
                for sp in AVOID_SPLITS
            ]
        ),
    log:
        res("logs/avoid/evaluate/{model}.log"),
    benchmark:
        res("benchmarks/avoid/evaluate/{model}.tsv")
    wildcard_constraints:
        model=alternatives(PLAN.avoid_scored),


rule avoid_models:
    input:
        pred=[
            res(f"avoid/predictions/{m}/{AVOID_SCENARIO}/{sp}.npz")
            for m in PLAN.avoid_scored
            for sp in AVOID_SPLITS
        ],
    output:
        **prov(table=reported("tables/avoid_models.csv", "Closed loop")),
    log:
        res("logs/avoid/models.log"),
    benchmark:
        res("benchmarks/avoid/models.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=params_of("avoid_models"),
        seed=config["seed"],
        code=code_hash("avoid_models"),
    shell:
        "dpm avoid-models --params {params.cfg:q} --seed {params.seed}"
        " --predictions {input.pred} --table {output.table} > {log} 2>&1"


# A controller's closed-loop episodes, on avoid.scenario's val split (tau swept there) or on a
# test scenario (avoid_test, which also reads the validation choice).
rule avoid_val:
    input:
        unpack(lambda wildcards: PLAN.avoid_inputs(wildcards.controller)),
    output:
        **prov(run=res("avoid/runs/{controller}/{scenario}/val.npz")),
    log:
        res("logs/avoid/run/{controller}_{scenario}_val.log"),
    benchmark:
        res("benchmarks/avoid/run/{controller}_{scenario}_val.tsv")
    wildcard_constraints:
        controller="|".join(PLAN.avoid_controllers + PLAN.avoid_round_models),
        scenario=AVOID_SCENARIO,
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    params:
        cfg=lambda w: avoid_params("avoid", w.scenario, w.controller),
        seed=config["seed"],
        split="val",
        controller=lambda w: round_base(w.controller),  # a round's plan-r{r}: plan
        # --model / --ddm / --thresholds / --choice: what the controller reads
        flags=lambda wildcards, input: " ".join(f"--{k} {v}" for k, v in input.items()),
        code=code_hash("avoid"),
    shell:
        "LP_NUM_THREADS={threads} dpm avoid --params {params.cfg:q} --seed {params.seed}"
        " --controller {params.controller} --scenario {wildcards.scenario} --split {params.split}"
        " {params.flags} --out {output.run} --threads {threads} > {log} 2>&1"


use rule avoid_val as avoid_test with:
    input:
        unpack(lambda wildcards: PLAN.avoid_inputs(wildcards.controller, test=True)),
    output:
        **prov(run=res("avoid/runs/{controller}/{scenario}/test.npz")),
    log:
        res("logs/avoid/run/{controller}_{scenario}_test.log"),
    benchmark:
        res("benchmarks/avoid/run/{controller}_{scenario}_test.tsv")
    wildcard_constraints:
        controller="|".join(PLAN.avoid_controllers),
        scenario="|".join(PLAN.avoid_test),
    params:
        split="test",


rule avoid_tau:
    input:
        runs=PLAN.avoid_runs("val"),
    output:
        **prov(
            choice=res("avoid/choice.json"),
            sweep=reported("tables/avoid_sweep.csv", "Closed loop"),
        ),
    log:
        res("logs/avoid/tau.log"),
    benchmark:
        res("benchmarks/avoid/tau.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        cfg=params_of("avoid_tau"),
        code=code_hash("avoid_tau"),
    shell:
        "dpm avoid-tau --params {params.cfg:q} --runs {input.runs} --out {output.choice}"
        " --sweep {output.sweep} > {log} 2>&1"


# round r's choice: the validation runs with plan-r{r}'s in place of the plan controller's
use rule avoid_tau as avoid_tau_round with:
    input:
        runs=lambda wildcards: PLAN.avoid_runs("val", int(wildcards.round)),
    output:
        **prov(
            choice=res("avoid/rounds/choice-r{round}.json"),
            sweep=res("avoid/rounds/sweep-r{round}.csv"),
        ),
    log:
        res("logs/avoid/tau_r{round}.log"),
    benchmark:
        res("benchmarks/avoid/tau_r{round}.tsv")
    wildcard_constraints:
        round=r"[1-9]\d*",


rule avoid_keep:
    input:
        models=PLAN.avoid_rounds_of("model"),
        choices=PLAN.avoid_rounds_of("choice"),
        sweeps=PLAN.avoid_rounds_of("sweep"),
    output:
        **prov(
            model=res("avoid/models/plan-kept.safetensors"),
            choice=res("avoid/choice-kept.json"),
            sweep=res("avoid/sweep-kept.csv"),
            table=reported("tables/avoid_rounds.csv", "Closed loop"),
        ),
    log:
        res("logs/avoid/keep.log"),
    benchmark:
        res("benchmarks/avoid/keep.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        cfg=params_of("avoid_keep"),
        code=code_hash("avoid_keep"),
    shell:
        "dpm avoid-keep --params {params.cfg:q} --models {input.models}"
        " --choices {input.choices} --sweeps {input.sweeps} --model-out {output.model}"
        " --choice-out {output.choice} --sweep-out {output.sweep} --table {output.table}"
        " > {log} 2>&1"


rule avoid_report:
    input:
        runs=PLAN.avoid_runs("test"),
        sweep=PLAN.avoid_sweep(),
        choice=PLAN.avoid_choice(),
    output:
        **prov(
            table=reported("tables/avoid.csv", "Closed loop"),
            figure=reported("figures/avoid_tradeoff.png", "Closed loop"),
        ),
    log:
        res("logs/avoid/report.log"),
    benchmark:
        res("benchmarks/avoid/report.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        cfg=params_of("avoid_report"),
        seed=config["seed"],
        code=code_hash("avoid_report"),
    shell:
        "dpm avoid-report --params {params.cfg:q} --seed {params.seed} --runs {input.runs}"
        " --sweep {input.sweep} --choice {input.choice} --table {output.table}"
        " --figure {output.figure} > {log} 2>&1"


rule avoid_video:
    input:
        run=res(f"avoid/runs/{PLAN.avoid_video}/{AVOID_SCENARIO}/test.npz"),
    output:
        **prov(videos=videos(PLAN.avoid_videos(), "avoid_video", "Closed loop")),
    log:
        res("logs/avoid/video.log"),
    benchmark:
        res("benchmarks/avoid/video.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        cfg=params_of("avoid_video"),
        code=code_hash("avoid_video"),
    shell:
        "dpm avoid-video --params {params.cfg:q} --run {input.run} --out {output.videos}"
        " > {log} 2>&1"
