# Stage train_pam (thesis §3.2, Eq. 3.5-3.8, Fig. 3.5): one Perceptual Anticipation Model per
# grid configuration (ConvLSTM-SA-D, ConvGRU-F, ...), trained on the train splits of the
# training scenarios (`train: true`; the thesis: bar1_cw) with early stopping on their val splits;
# plus the model baselines (pam.baselines: SA-only, no frames). {replicate} is '' for the first of
# pam.seeds (the plain paths) and 'seed{s}/' for each other seed (configs/seeds.yaml).


rule train_pam:
    input:
        train_data=[res(f"data/{s}/train.npz") for s in TRAINING],
        train_labels=[res(f"labels/{s}/train.npz") for s in TRAINING],
        val_data=[res(f"data/{s}/val.npz") for s in TRAINING],
        val_labels=[res(f"labels/{s}/val.npz") for s in TRAINING],
    output:
        **prov(model=res("models/pam/{replicate}{config}.safetensors")),
    log:
        res("logs/train_pam/{replicate}{config}.log"),
    benchmark:
        res("benchmarks/train_pam/{replicate}{config}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.pam_configs),
        replicate=REPLICATE,
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=params_of("train_pam"),
        seed=lambda wildcards: PLAN.replicate_seed(wildcards.replicate),
        name=lambda wildcards: wildcards.config,
        # avoid_train_pam: ' --train-branches PATH --train-branch-labels PATH [--init PATH]'
        more="",
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {params.name}"
        " --train-data {input.train_data} --train-labels {input.train_labels}{params.more}"
        " --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"
