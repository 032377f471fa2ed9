# Stage render: the thesis' Tables 4.1-4.6 (CSV) and Figures 4.2, 4.3, 4.5, 4.8, 4.11 (PNG)
# from the stored predictions; each is a report() output with its caption in workflow/report/.
import os


rule tables:
    input:
        predictions=predictions(),
    output:
        **{t: reported(f"results/tables/{t}.csv", t, "Tables") for t in TABLES},
        **{f"{t}_prov": f"results/tables/{t}.csv.prov.json" for t in TABLES},
    log:
        "logs/tables.log",
    benchmark:
        "benchmarks/tables.tsv"
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=section("evaluate"),
        code=code_hash("render"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm tables --params {params.cfg:q} --predictions {input.predictions}"
        " --out-dir {params.out_dir} > {log} 2>&1"


rule figures:
    input:
        predictions=predictions(),
        models=saliency_model(),
        data="results/data/bar1_cw/test.npz",
    output:
        **{f: reported(f"results/figures/{f}.png", f, "Figures") for f in FIGURES},
        **{f"{f}_prov": f"results/figures/{f}.png.prov.json" for f in FIGURES},
    log:
        "logs/figures.log",
    benchmark:
        "benchmarks/figures.tsv"
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        cfg=section("evaluate"),
        code=code_hash("render"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm figures --params {params.cfg:q} --predictions {input.predictions}"
        " --models {input.models} --data {input.data} --out-dir {params.out_dir}"
        " --threads {threads} > {log} 2>&1"
