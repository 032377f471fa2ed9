# Stage train_pam (thesis §3.2, Eq. 3.5-3.8, Fig. 3.5): one Perceptual Anticipation Model per
# grid configuration (ConvLSTM-SA-D, ConvGRU-F, ...), trained on the train splits of the
# training scenarios (`train: true`; the thesis: bar1_cw) with early stopping on their val splits.
import re


rule train_pam:
    input:
        train_data=[f"results/data/{s}/train.npz" for s in TRAINING],
        train_labels=[f"results/labels/{s}/train.npz" for s in TRAINING],
        val_data=[f"results/data/{s}/val.npz" for s in TRAINING],
        val_labels=[f"results/labels/{s}/val.npz" for s in TRAINING],
    output:
        model="results/models/pam/{config}.safetensors",
        model_prov="results/models/pam/{config}.safetensors.prov.json",
    log:
        "logs/train_pam/{config}.log",
    benchmark:
        "benchmarks/train_pam/{config}.tsv"
    wildcard_constraints:
        config="|".join(re.escape(c) for c in pam_configs()),
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=params_of("train_pam"),
        seed=config["seed"],
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {wildcards.config}"
        " --train-data {input.train_data} --train-labels {input.train_labels}"
        " --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"
