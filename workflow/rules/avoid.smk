# The closed loop (thesis ch. 5, future work; dpm/avoid): varied episodes of avoid.scenario
# (the task interrupted by the controller's maneuvers) and counterfactual branches (every
# candidate rolled out at random steps: avoid.branches), labelled by the bars' DDM, train the
# closed loop's PAMs (vision, sa, plan: pam.plan_steps = avoid.plan_steps); each controller then
# runs closed-loop episodes, tau swept on validation, and is scored on the test scenarios
# against the uncontrolled arm on the same bars: tables/avoid.csv, figures/avoid_tradeoff.png.


include: "avoid_common.smk"


rule avoid_simulate:
    output:
        data=res("avoid/data/{scenario}/{split}.npz"),
        data_prov=res("avoid/data/{scenario}/{split}.npz.prov.json"),
    log:
        res("logs/avoid/simulate/{scenario}_{split}.log"),
    benchmark:
        res("benchmarks/avoid/simulate/{scenario}_{split}.tsv")
    wildcard_constraints:
        scenario=AVOID_SCENARIO,
        split="train|val|test",
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    params:
        cfg=lambda wildcards: avoid_params("simulate", wildcards.scenario),
        seed=config["seed"],
        code=code_hash("simulate"),
    shell:
        "LP_NUM_THREADS={threads} dpm simulate --params {params.cfg:q} --seed {params.seed}"
        " --scenario {wildcards.scenario} --split {wildcards.split} --out {output.data} > {log} 2>&1"


rule avoid_branch:
    output:
        data=res("avoid/data/{scenario}/branches.npz"),
        data_prov=res("avoid/data/{scenario}/branches.npz.prov.json"),
    log:
        res("logs/avoid/branch/{scenario}.log"),
    benchmark:
        res("benchmarks/avoid/branch/{scenario}.tsv")
    wildcard_constraints:
        scenario=AVOID_SCENARIO,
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
    shell:
        "LP_NUM_THREADS={threads} dpm avoid-branch --params {params.cfg:q} --seed {params.seed}"
        " --scenario {wildcards.scenario} --out {output.data} > {log} 2>&1"


rule avoid_label:
    input:
        ddm=res("models/ddm.safetensors"),
        thresholds=res("labels/thresholds.json"),
        data=res("avoid/data/{scenario}/{split}.npz"),
    output:
        labels=res("avoid/labels/{scenario}/{split}.npz"),
        labels_prov=res("avoid/labels/{scenario}/{split}.npz.prov.json"),
    log:
        res("logs/avoid/label/{scenario}_{split}.log"),
    benchmark:
        res("benchmarks/avoid/label/{scenario}_{split}.tsv")
    priority: PRIORITY["label"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        cfg=avoid_params("label"),
        seed=config["seed"],
        code=code_hash("label"),
    shell:
        "dpm label --params {params.cfg:q} --seed {params.seed} --ddm {input.ddm}"
        " --thresholds {input.thresholds} --data {input.data} --out {output.labels}"
        " --threads {threads} > {log} 2>&1"


rule avoid_train_pam:
    input:
        unpack(avoid_branch_inputs),
        train_data=res(f"avoid/data/{AVOID_SCENARIO}/train.npz"),
        train_labels=res(f"avoid/labels/{AVOID_SCENARIO}/train.npz"),
        val_data=res(f"avoid/data/{AVOID_SCENARIO}/val.npz"),
        val_labels=res(f"avoid/labels/{AVOID_SCENARIO}/val.npz"),
    output:
        model=res("avoid/models/{role}.safetensors"),
        model_prov=res("avoid/models/{role}.safetensors.prov.json"),
    log:
        res("logs/avoid/train_pam/{role}.log"),
    benchmark:
        res("benchmarks/avoid/train_pam/{role}.tsv")
    wildcard_constraints:
        role="|".join(AVOID_USED) or "^$",
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=lambda wildcards: avoid_params("train_pam", role=wildcards.role),
        name=lambda wildcards: AVOID["models"][wildcards.role],
        branches=avoid_branch_flags,
        seed=config["seed"],
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {params.name}"
        " --train-data {input.train_data} --train-labels {input.train_labels}"
        " {params.branches} --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"


rule avoid_evaluate:
    input:
        model=avoid_model,
        data=[res(f"avoid/data/{AVOID_SCENARIO}/{sp}.npz") for sp in ("val", "test")],
        labels=[
            res(f"avoid/labels/{AVOID_SCENARIO}/{sp}.npz") for sp in ("val", "test")
        ],
    output:
        pred=[
            res(f"avoid/predictions/{{model}}/{AVOID_SCENARIO}/{sp}.npz")
            for sp in ("val", "test")
        ],
        pred_prov=[
            res(f"avoid/predictions/{{model}}/{AVOID_SCENARIO}/{sp}.npz.prov.json")
            for sp in ("val", "test")
        ],
    log:
        res("logs/avoid/evaluate/{model}.log"),
    benchmark:
        res("benchmarks/avoid/evaluate/{model}.tsv")
    wildcard_constraints:
        model="|".join(re.escape(m) for m in AVOID_SCORED),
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


rule avoid_models:
    input:
        pred=[
            res(f"avoid/predictions/{m}/{AVOID_SCENARIO}/{sp}.npz")
            for m in AVOID_SCORED
            for sp in ("val", "test")
        ],
    output:
        table=report(
            res("tables/avoid_models.csv"),
            caption="../report/avoid_models.rst",
            category="Closed loop",
        ),
        table_prov=res("tables/avoid_models.csv.prov.json"),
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


rule avoid_val:
    input:
        unpack(avoid_inputs),
    output:
        run=res("avoid/runs/{controller}/{scenario}/val.npz"),
        run_prov=res("avoid/runs/{controller}/{scenario}/val.npz.prov.json"),
    log:
        res("logs/avoid/run/{controller}_{scenario}_val.log"),
    benchmark:
        res("benchmarks/avoid/run/{controller}_{scenario}_val.tsv")
    wildcard_constraints:
        controller="|".join(AVOID_CONTROLLERS),
        scenario=AVOID_SCENARIO,
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    params:
        cfg=lambda wildcards: avoid_params(
            "avoid", wildcards.scenario, wildcards.controller
        ),
        seed=config["seed"],
        flags=avoid_flags,
        code=code_hash("avoid"),
    shell:
        "LP_NUM_THREADS={threads} dpm avoid --params {params.cfg:q} --seed {params.seed}"
        " --controller {wildcards.controller} --scenario {wildcards.scenario} --split val"
        " {params.flags} --out {output.run} --threads {threads} > {log} 2>&1"


rule avoid_tau:
    input:
        runs=avoid_runs("val"),
    output:
        choice=res("avoid/choice.json"),
        choice_prov=res("avoid/choice.json.prov.json"),
        sweep=report(
            res("tables/avoid_sweep.csv"),
            caption="../report/avoid_sweep.rst",
            category="Closed loop",
        ),
        sweep_prov=res("tables/avoid_sweep.csv.prov.json"),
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


rule avoid_test:
    input:
        unpack(avoid_test_inputs),
    output:
        run=res("avoid/runs/{controller}/{scenario}/test.npz"),
        run_prov=res("avoid/runs/{controller}/{scenario}/test.npz.prov.json"),
    log:
        res("logs/avoid/run/{controller}_{scenario}_test.log"),
    benchmark:
        res("benchmarks/avoid/run/{controller}_{scenario}_test.tsv")
    wildcard_constraints:
        controller="|".join(AVOID_CONTROLLERS),
        scenario="|".join(AVOID_TEST),
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    params:
        cfg=lambda wildcards: avoid_params(
            "avoid", wildcards.scenario, wildcards.controller
        ),
        seed=config["seed"],
        flags=avoid_flags,
        code=code_hash("avoid"),
    shell:
        "LP_NUM_THREADS={threads} dpm avoid --params {params.cfg:q} --seed {params.seed}"
        " --controller {wildcards.controller} --scenario {wildcards.scenario} --split test"
        " {params.flags} --out {output.run} --threads {threads}"
        " > {log} 2>&1"


rule avoid_report:
    input:
        runs=avoid_runs("test"),
        sweep=res("tables/avoid_sweep.csv"),
        choice=res("avoid/choice.json"),
    output:
        table=report(
            res("tables/avoid.csv"),
            caption="../report/avoid.rst",
            category="Closed loop",
        ),
        table_prov=res("tables/avoid.csv.prov.json"),
        figure=report(
            res("figures/avoid_tradeoff.png"),
            caption="../report/avoid_tradeoff.rst",
            category="Closed loop",
        ),
        figure_prov=res("figures/avoid_tradeoff.png.prov.json"),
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
        run=res(f"avoid/runs/{AVOID_VIDEO}/{AVOID_SCENARIO}/test.npz"),
    output:
        videos=videos(avoid_videos(), "../report/avoid_video.rst", "Closed loop"),
        videos_prov=[f"{v}.prov.json" for v in avoid_videos()],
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
