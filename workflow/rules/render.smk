# Stage render: the thesis' Tables 4.1-4.6 (CSV) and Figures 4.2, 4.3, 4.5, 4.8, 4.11 (PNG)
# from the stored predictions; each is a report() output with its caption in workflow/report/.

TABLES = {
    "test": "Table 4.2: configurations on the test set",
    "train": "Table 4.1: configurations on the training set",
    "test_protocols": "Test set under every label x threshold protocol",
    "horizons": "Table 4.3: each predictor of the best configuration",
    "generalization": "Tables 4.4-4.6: generalization scenarios",
}
FIGURES = ("collision_example", "roc_horizons", "spikes", "anticipation", "saliency")


def render_targets():
    """Every table and figure the render rules produce (all_targets() includes them)."""
    return [f"results/tables/{t}.csv" for t in TABLES] + [
        f"results/figures/{f}.png" for f in FIGURES
    ]


def saliency_model():
    """Fig. 4.8's model: evaluate.saliency_config when it is in the grid, else the grid's first."""
    names = pam_configs()
    wanted = config["evaluate"].get("saliency_config")
    return f"results/models/pam/{wanted if wanted in names else names[0]}.safetensors"


def _reported(path, name, category):
    return report(path, caption=f"../report/{name}.rst", category=category)


rule tables:
    input:
        predictions=predictions(),
    output:
        **{
            t: _reported(f"results/tables/{t}.csv", t, "Anticipation: tables")
            for t in TABLES
        },
        **{f"{t}_prov": f"results/tables/{t}.csv.prov.json" for t in TABLES},
    log:
        "logs/tables.log",
    benchmark:
        "benchmarks/tables.tsv"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        cfg=section("evaluate"),
        code=code_hash("render"),
    shell:
        "dpm tables --params '{params.cfg}' --predictions {input.predictions}"
        " --out-dir results/tables > {log} 2>&1"


rule figures:
    input:
        predictions=predictions(),
        models=saliency_model(),
        data="results/data/bar1_cw/test.npz",
    output:
        **{
            f: _reported(f"results/figures/{f}.png", f, "Anticipation: figures")
            for f in FIGURES
        },
        **{f"{f}_prov": f"results/figures/{f}.png.prov.json" for f in FIGURES},
    log:
        "logs/figures.log",
    benchmark:
        "benchmarks/figures.tsv"
    threads: THREADS
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        cfg=section("evaluate"),
        code=code_hash("render"),
    shell:
        "dpm figures --params '{params.cfg}' --predictions {input.predictions}"
        " --models {input.models} --data {input.data} --out-dir results/figures"
        " --threads {threads} > {log} 2>&1"
