# Stage render: the thesis' Tables 4.1-4.6 (CSV) and Figures 4.2, 4.3, 4.5, 4.8, 4.11 (PNG)
# from the stored predictions, and results/results.md from the tables; each is a report() output
# with its caption in workflow/report/.
import os


rule tables:
    input:
        predictions=predictions(),
    output:
        **{t: reported(res(f"tables/{t}.csv"), t, "Tables") for t in TABLES},
        **{f"{t}_prov": res(f"tables/{t}.csv.prov.json") for t in TABLES},
    log:
        res("logs/tables.log"),
    benchmark:
        res("benchmarks/tables.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=params_of("tables"),
        seed=config["seed"],
        code=code_hash("tables"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm tables --params {params.cfg:q} --seed {params.seed} --predictions {input.predictions}"
        " --out-dir {params.out_dir} > {log} 2>&1"


# seeds.csv: every configuration trained per seed of pam.seeds (configs/seeds.yaml), its mean
# test MCC with a seed x episode bootstrap interval and paired differences (dpm/render/seeds.py).
rule seeds_table:
    input:
        predictions=[
            p
            for r in replicates()
            for p in predictions(
                pairs=[(TRAINING[0], "val"), (TRAINING[0], "test")], replicate=r
            )
        ],
    output:
        table=reported(res("tables/seeds.csv"), "seeds", "Tables"),
        table_prov=res("tables/seeds.csv.prov.json"),
    log:
        res("logs/seeds_table.log"),
    benchmark:
        res("benchmarks/seeds_table.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=params_of("seeds_table"),
        seed=config["seed"],
        seeds=" ".join(str(s) for s in pam_seeds()),
        code=code_hash("seeds_table"),
    shell:
        "dpm seeds-table --params {params.cfg:q} --seed {params.seed} --seeds {params.seeds}"
        " --predictions {input.predictions} --out {output.table} > {log} 2>&1"


rule figures:
    input:
        predictions=predictions(),
        models=saliency_model(),
        data=res(f"data/{TRAINING[0]}/test.npz"),
    output:
        **{f: reported(res(f"figures/{f}.png"), f, "Figures") for f in FIGURES},
        **{f"{f}_prov": res(f"figures/{f}.png.prov.json") for f in FIGURES},
    log:
        res("logs/figures.log"),
    benchmark:
        res("benchmarks/figures.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        cfg=params_of("figures"),
        seed=config["seed"],
        code=code_hash("figures"),
        out_dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        "dpm figures --params {params.cfg:q} --seed {params.seed} --predictions {input.predictions}"
        " --models {input.models} --data {input.data} --out-dir {params.out_dir}"
        " --threads {threads} > {log} 2>&1"


# results.md: every table (the bar experiment's, then the HRI experiment's) with its caption,
# the machine and the whole config, rendered from the CSVs (each checked against its sidecar);
# and beside each CSV its caption as tables/{table}.md. The captions are inputs so that an edit
# rerenders the page; they are documentation, not data, so the sidecar hashes only the tables.
PAGE_TABLES = RESULTS_TABLES + [f"hri_{t}" for t in HRI_TABLES]
PAGE_TABLES += ["avoid", "avoid_sweep", "avoid_models"]  # the closed loop (avoid.smk)


rule results_page:
    input:
        tables=[res(f"tables/{t}.csv") for t in PAGE_TABLES],
        tables_prov=[res(f"tables/{t}.csv.prov.json") for t in PAGE_TABLES],
        captions=[f"workflow/report/{t}.rst" for t in PAGE_TABLES],
    output:
        page=report(
            res("results.md"),
            caption="../report/results.rst",
            category="Results",
        ),
        page_prov=res("results.md.prov.json"),
        beside=[res(f"tables/{t}.md") for t in PAGE_TABLES],
        beside_prov=[res(f"tables/{t}.md.prov.json") for t in PAGE_TABLES],
    log:
        res("logs/results_page.log"),
    benchmark:
        res("benchmarks/results_page.tsv")
    conda:
        "../../envs/dpm.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        cfg=params_of("results_page"),
        run_config=json.dumps(config, sort_keys=True),
        threads=THREADS,
        code=code_hash("results_page"),
    shell:
        "dpm results-md --params {params.cfg:q} --tables {input.tables}"
        " --captions {input.captions} --run-config {params.run_config:q}"
        " --threads {params.threads} --out {output.page} --beside {output.beside}"
        " > {log} 2>&1"
