# Stage evaluate (thesis §4.1.2-4.1.4): every trained PAM configuration over every scenario
# split, stored as predictions with their DDM-label and contact-truth targets.
import re


def predictions(configs=None, pairs=None):
    """Predictions files of the given configs x (scenario, split) pairs (default: all)."""
    configs = pam_configs() if configs is None else configs
    pairs = scenario_splits() if pairs is None else pairs
    return [
        f"results/predictions/{c}/{sc}/{sp}.npz" for c in configs for sc, sp in pairs
    ]


rule evaluate:
    input:
        model="results/models/pam/{config}.safetensors",
        data="results/data/{scenario}/{split}.npz",
        labels="results/labels/{scenario}/{split}.npz",
    output:
        pred="results/predictions/{config}/{scenario}/{split}.npz",
        pred_prov="results/predictions/{config}/{scenario}/{split}.npz.prov.json",
    log:
        "logs/evaluate/{config}/{scenario}/{split}.log",
    benchmark:
        "benchmarks/evaluate/{config}/{scenario}/{split}.tsv"
    wildcard_constraints:
        config="|".join(re.escape(c) for c in pam_configs()),
        scenario="|".join(SCENARIOS),
        split="train|val|test",
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=20,
    params:
        cfg=section("evaluate"),
        code=code_hash("evaluate"),
    shell:
        "dpm evaluate --params '{params.cfg}' --model {input.model} --data {input.data}"
        " --labels {input.labels} --out {output.pred} --threads {threads} > {log} 2>&1"
