# Stage evaluate (thesis §4.1.2-4.1.4): every trained PAM configuration over every scenario
# split, stored as predictions with their DDM-label and contact-truth targets. One job per
# configuration: a job's start (torch import, model load) costs more than one split's inference.
# {replicate}: '' or 'seed{s}/', as train_pam's.


rule evaluate:
    input:
        model=res("models/pam/{replicate}{config}.safetensors"),
        data=[res(f"data/{sc}/{sp}.npz") for sc, sp in PLAN.scenario_splits],
        labels=[res(f"labels/{sc}/{sp}.npz") for sc, sp in PLAN.scenario_splits],
    output:
        **prov(
            pred=[
                res(f"predictions/{{replicate}}{{config}}/{sc}/{sp}.npz")
                for sc, sp in PLAN.scenario_splits
            ]
        ),
    log:
        res("logs/evaluate/{replicate}{config}.log"),
    benchmark:
        res("benchmarks/evaluate/{replicate}{config}.tsv")
    wildcard_constraints:
        config=alternatives(PLAN.pam_configs),
        replicate=REPLICATE,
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
