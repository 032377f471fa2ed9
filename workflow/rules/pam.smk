# Stage train_pam (thesis §3.2, Eq. 3.5-3.8, Fig. 3.5): one Perceptual Anticipation Model per
# grid configuration (ConvLSTM-SA-D, ConvGRU-F, ...), trained on bar1_cw train with model
# selection / early stopping on bar1_cw val; plus the model baselines (pam.baselines: SA-only,
# no frames). {replicate} is '' for the first of pam.seeds (the plain paths) and 'seed{s}/' for
# each other seed (configs/seeds.yaml): one rule, the first seed's paths unchanged.
import re


rule train_pam:
    input:
        train_data="results/data/bar1_cw/train.npz",
        train_labels="results/labels/bar1_cw/train.npz",
        val_data="results/data/bar1_cw/val.npz",
        val_labels="results/labels/bar1_cw/val.npz",
    output:
        model="results/models/pam/{replicate}{config}.safetensors",
        model_prov="results/models/pam/{replicate}{config}.safetensors.prov.json",
    log:
        "logs/train_pam/{replicate}{config}.log",
    benchmark:
        "benchmarks/train_pam/{replicate}{config}.tsv"
    wildcard_constraints:
        config="|".join(re.escape(c) for c in pam_configs()),
        replicate=REPLICATE,
    priority: PRIORITY["train_pam"]
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        cfg=section("pam"),
        seed=lambda wildcards: replicate_seed(wildcards.replicate),
        code=code_hash("train_pam"),
    shell:
        "dpm train-pam --params {params.cfg:q} --seed {params.seed} --name {wildcards.config}"
        " --train-data {input.train_data} --train-labels {input.train_labels}"
        " --val-data {input.val_data} --val-labels {input.val_labels}"
        " --out {output.model} --threads {threads} > {log} 2>&1"
