# Stage render: the thesis' Tables 4.1-4.6 (CSV) and Figures 4.2, 4.3, 4.5, 4.8, 4.11 (PNG)
# from the stored predictions, and results/results.md from the tables; each is a report() output
# with its caption in workflow/report/.


rule tables:
    input:
        predictions=PLAN.predictions(),
    output:
        **reported_all(TABLES, "tables/{}.csv", PAM, "Tables"),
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
            for r in PLAN.replicates
            for p in PLAN.predictions(
                pairs=[(TRAINING[0], "val"), (TRAINING[0], "test")], replicate=r
            )
        ],
    output:
        **prov(table=reported("tables/seeds.csv", PAM, "Tables")),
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
        seeds=" ".join(str(s) for s in PLAN.seeds),
        code=code_hash("seeds_table"),
    shell:
        "dpm seeds-table --params {params.cfg:q} --seed {params.seed} --seeds {params.seeds}"
        " --predictions {input.predictions} --out {output.table} > {log} 2>&1"


rule figures:
    input:
        predictions=PLAN.predictions(),
        models=saliency_model(),
        data=res(f"data/{TRAINING[0]}/test.npz"),
    output:
        **reported_all(FIGURES, "figures/{}.png", PAM, "Figures"),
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


# results.md: every table (the bar experiment's, the HRI experiment's, the closed loop's) with
# its caption, the machine and the whole config, rendered from the CSVs (each checked against its
# sidecar); and beside each CSV its caption as tables/{table}.md. The captions are inputs so that
# an edit rerenders the page; they are documentation, not data, so the sidecar hashes only the
# tables.
rule results_page:
    input:
        tables=[res(f"tables/{t}.csv") for t in PLAN.page_tables()],
        tables_prov=[res(f"tables/{t}.csv.prov.json") for t in PLAN.page_tables()],
        captions=[f"workflow/report/{t}.rst" for t in PLAN.page_tables()],
    output:
        **prov(
            page=reported("results.md", "Results"),
            beside=[res(f"tables/{t}.md") for t in PLAN.page_tables()],
        ),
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
