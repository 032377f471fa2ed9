# Stage evaluate (thesis §4.1.2-4.1.4): every trained PAM configuration over every scenario
# split, stored as predictions with their DDM-label and contact-truth targets.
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
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=20,
    params:
        cfg=section("evaluate"),
        code=code_hash("evaluate"),
    shell:
        "dpm evaluate --params {params.cfg:q} --model {input.model} --data {input.data}"
        " --labels {input.labels} --out {output.pred} --threads {threads} > {log} 2>&1"
