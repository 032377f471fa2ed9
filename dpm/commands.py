"""The `dpm` subcommands: each one's module, help line and arguments (dpm/cli.py builds the
parser from this table and dispatches). One entry a stage command, in the pipeline's order.
"""

from __future__ import annotations

# subcommand -> (module whose main(args) runs it, help, [(flags, argparse kwargs), ...])
PARAMS = (("--params",), {"help": "the stage's config section, as JSON"})
_SEED = (
    ("--seed",),
    {"type": int, "help": "the config's global seed (default with --configfile: its seed)"},
)
CONFIGFILE = (
    ("--configfile",),
    {
        "nargs": "+",
        "metavar": "YAML",
        "help": "instead of --params: the stage's section of config.yaml overlaid with these files",
    },
)
_THREADS = (("--threads",), {"type": int, "default": 1, "help": "torch threads"})


def _req(flag: str, help_: str, nargs: str | None = None) -> tuple[tuple[str], dict]:
    kw: dict = {"required": True, "help": help_}
    if nargs:
        kw["nargs"] = nargs
    return (flag,), kw


COMMANDS: dict[str, tuple[str, str, list[tuple[tuple[str, ...], dict]]]] = {
    "babble": (
        "dpm.babble",
        "motor babbling of the obstacle-free arm (Eq. 3.1, Fig. 3.1-3.2)",
        [
            PARAMS,
            _SEED,
            _req("--out", "babbling triplets .npz"),
            _req("--fig-coverage", "Fig. 3.1 analogue .png"),
            _req("--fig-end-effector", "Fig. 3.2 analogue .png"),
        ],
    ),
    "simulate": (
        "dpm.simulate",
        "episodes of the arm's periodic policy while bars rotate and hit it (§4.1)",
        [
            PARAMS,
            _SEED,
            _req("--scenario", "scenario slug, e.g. bar1_cw"),
            _req("--split", "train, val or test"),
            _req("--out", "episodes .npz"),
            (("--figure",), {"default": None, "help": "scene strip .png around one contact"}),
        ],
    ),
    "train-ddm": (
        "dpm.ddm",
        "grid-search and train the Deep Dynamics Model on babbling (§3.1)",
        [
            PARAMS,
            _SEED,
            _req("--babble", "babbling .npz"),
            _req("--out", "model .safetensors"),
            _req("--grid-table", "grid scores .csv"),
            _THREADS,
        ],
    ),
    "label-threshold": (
        "dpm.label",
        "the perturbation threshold: a quantile of the score on held-out babbling (Eq. 3.4)",
        [
            PARAMS,
            _SEED,
            _req("--ddm", "DDM .safetensors"),
            _req("--babble", "babbling .npz (nominal data)"),
            _req("--out", "thresholds .json"),
            _THREADS,
        ],
    ),
    "label": (
        "dpm.label",
        "MC-dropout perturbation scores and self-supervised labels (Eq. 3.2-3.4)",
        [
            PARAMS,
            _SEED,
            _req("--ddm", "DDM .safetensors"),
            _req("--thresholds", "thresholds .json of dpm label-threshold"),
            _req("--data", "episodes .npz"),
            _req("--out", "labels .npz"),
            _THREADS,
        ],
    ),
    "label-report": (
        "dpm.label",
        "labels against the simulator's contact truth: table and Fig. 3.4 analogue",
        [
            PARAMS,
            _req("--data", "episodes .npz files", nargs="+"),
            _req("--labels", "labels .npz files, in the same order", nargs="+"),
            _req("--table", "labels.csv"),
            _req("--figure", "perturbation_score.png"),
        ],
    ),
    "train-pam": (
        "dpm.pam.stage",
        "train one Perceptual Anticipation Model configuration (§3.2, Eq. 3.5-3.8)",
        [
            PARAMS,
            _SEED,
            _req("--name", "configuration, e.g. ConvLSTM-SA-D"),
            _req("--train-data", "train episodes .npz, one per training scenario", nargs="+"),
            _req("--train-labels", "their labels .npz, in the same order", nargs="+"),
            (("--train-branches",), {"nargs": "*", "default": [], "help": "branches .npz"}),
            (("--train-branch-labels",), {"nargs": "*", "default": [], "help": "their labels"}),
            _req("--val-data", "val episodes .npz, one per training scenario", nargs="+"),
            _req("--val-labels", "their labels .npz, in the same order", nargs="+"),
            _req("--out", "model .safetensors"),
            _THREADS,
        ],
    ),
    "evaluate": (
        "dpm.evaluate",
        "run a trained PAM over scenario splits and store its predictions",
        [
            PARAMS,
            _req("--model", "PAM .safetensors"),
            _req("--data", "episodes .npz files", nargs="+"),
            _req("--labels", "labels .npz files, in the same order", nargs="+"),
            _req("--out", "predictions .npz files, in the same order", nargs="+"),
            _THREADS,
        ],
    ),
    "tables": (
        "dpm.render.tables",
        "the thesis' tables (4.1-4.6) from stored predictions",
        [
            PARAMS,
            _SEED,
            _req("--predictions", "predictions .npz files", nargs="+"),
            _req("--out-dir", "folder for the CSV tables"),
        ],
    ),
    "seeds-table": (
        "dpm.render.seeds",
        "seeds.csv: each configuration's test MCC over pam.seeds, paired differences",
        [
            PARAMS,
            _SEED,
            _req("--seeds", "pam.seeds, the first being the plain paths' models", nargs="+"),
            _req("--predictions", "bar1_cw val and test predictions of every seed", nargs="+"),
            _req("--out", "the CSV table"),
        ],
    ),
    "figures": (
        "dpm.render.figures",
        "the thesis' figures (4.2, 4.3, 4.5, 4.8, 4.11) from predictions and models",
        [
            PARAMS,
            _SEED,
            _req("--predictions", "predictions .npz files", nargs="+"),
            _req("--models", "PAM .safetensors files", nargs="+"),
            _req("--data", "bar1_cw test episodes .npz"),
            _req("--out-dir", "folder for the PNG figures"),
            (("--threads",), {"type": int, "default": 1, "help": "torch threads (saliency)"}),
        ],
    ),
    "results-md": (
        "dpm.render.markdown",
        "results.md: every table with its caption, the machine and the config, from the CSVs",
        [
            PARAMS,
            _req("--tables", "CSV tables (each with its provenance sidecar)", nargs="+"),
            _req("--captions", "caption .rst files, in the same order", nargs="+"),
            _req("--run-config", "the whole config the workflow ran with, as JSON"),
            _req("--out", "the Markdown page"),
            _req("--beside", "each table's caption as Markdown, in the same order", nargs="+"),
            (("--threads",), {"type": int, "default": 1, "help": "threads per job (reported)"}),
        ],
    ),
    "video": (
        "dpm.render.video",
        "one MP4 per test episode: camera frames, contact marks, the selected model's p_t+1..p_t+k",
        [
            PARAMS,
            _req("--data", "the episodes .npz (with --hri: the HRI train, val, test splits)", "+"),
            _req("--labels", "their labels .npz, in the same order", nargs="+"),
            _req("--predictions", "predictions of every config on bar1_cw val and the set", "+"),
            _req("--out", "one .mp4 per episode (ep00.mp4 ...; with --hri: S01.mp4 ...)", "+"),
            (("--hri",), {"action": "store_true", "help": "the HRI experiment's test subjects"}),
        ],
    ),
    "predict": (
        "dpm.predict",
        "run a trained PAM on recordings without labels (frames, states, actions)",
        [
            _req("--model", "model .safetensors"),
            _req("--data", "recording .npz: states, actions, depth and/or frame"),
            _req("--out", "predictions .npz"),
            (("--batch-size",), {"type": int, "default": 256, "help": "windows a batch"}),
            _THREADS,
        ],
    ),
    "simulate-hri": (
        "dpm.hri",
        "one simulated subject's session: walks in, touches or feints the moving arm (§4.2)",
        [
            PARAMS,
            _SEED,
            _req("--subject", "subject name, S01 .. S{hri.subjects}"),
            _req("--out", "session .npz"),
        ],
    ),
    "hri-folds": (
        "dpm.hri",
        "leave-subjects-out folds: train / val / test subjects (§4.2)",
        [PARAMS, _SEED, _req("--out", "folds .json")],
    ),
    "hri-split": (
        "dpm.hri",
        "stack one fold's subject sessions into one episodes file",
        [
            PARAMS,
            _req("--folds", "folds .json of dpm hri-folds"),
            _req("--split", "train, val or test"),
            _req("--subjects", "the fold's subject session .npz files", nargs="+"),
            _req("--out", "episodes .npz"),
        ],
    ),
    "hri-tables": (
        "dpm.hri",
        "the HRI tables (Tables 4.7-4.10, per subject, labels vs contact) from predictions",
        [
            PARAMS,
            _SEED,
            (("--bootstrap",), {"default": "{}", "help": "evaluate.bootstrap as JSON"}),
            _req("--folds", "folds .json"),
            _req("--data", "train, val, test, heldout episodes .npz of dpm hri-split", nargs="+"),
            _req("--labels", "their labels .npz, in the same order", nargs="+"),
            _req("--predictions", "predictions .npz, .../{config}/hri/{split}.npz", nargs="+"),
            _req("--out-dir", "folder for the CSV tables"),
        ],
    ),
    "hri-figures": (
        "dpm.hri",
        "the HRI figures (Fig. 4.7, 4.9, 4.11) from predictions and labels",
        [
            PARAMS,
            _req("--data", "train, val, test episodes .npz of dpm hri-split", nargs="+"),
            _req("--labels", "their labels .npz, in the same order", nargs="+"),
            _req("--predictions", "predictions .npz, .../{config}/hri/{split}.npz", nargs="+"),
            _req("--out-dir", "folder for the PNG figures"),
        ],
    ),
    "hri-curve-split": (
        "dpm.hri",
        "one learning-curve point's training sessions, cut to --steps, stacked",
        [
            PARAMS,
            _req("--folds", "folds .json of dpm hri-folds"),
            (("--steps",), {"type": int, "required": True, "help": "steps kept of each session"}),
            _req("--subjects", "training session .npz files, in the pool's order", nargs="+"),
            _req("--out", "episodes .npz"),
        ],
    ),
    "hri-curve": (
        "dpm.hri",
        "the HRI learning curve over people and minutes: table and figure",
        [
            PARAMS,
            _SEED,
            (("--bootstrap",), {"default": "{}", "help": "evaluate.bootstrap as JSON"}),
            _req("--data", "val and test episodes .npz of dpm hri-split", nargs="+"),
            _req("--labels", "their labels .npz, in the same order", nargs="+"),
            _req("--models", "the points' models, .../{configuration}/n{n}_s{s}.safetensors", "+"),
            _req("--predictions", "their predictions, .../{config}/n{n}_s{s}/{split}.npz", "+"),
            _req("--out-table", "hri_curve.csv"),
            _req("--out-figure", "hri_curve.png"),
        ],
    ),
    "avoid": (
        "dpm.avoid",
        "closed-loop episodes of one controller on one scenario split (thesis ch. 5)",
        [
            PARAMS,
            _SEED,
            _req("--controller", "none, reactive, random, vision, sa, plan or oracle"),
            _req("--scenario", "scenario slug, e.g. bar1_cw"),
            _req("--split", "val (tau swept) or test (at the choice)"),
            _req("--out", "runs .npz"),
            (("--model",), {"default": None, "help": "PAM .safetensors (vision, sa, plan)"}),
            (("--ddm",), {"default": None, "help": "DDM .safetensors (reactive)"}),
            (("--thresholds",), {"default": None, "help": "thresholds .json (reactive)"}),
            (("--choice",), {"default": None, "help": "choice.json of dpm avoid-tau (test)"}),
            _THREADS,
        ],
    ),
    "avoid-branch": (
        "dpm.avoid",
        "counterfactual branches: every candidate plan rolled out at random steps (ch. 5)",
        [PARAMS, _SEED, _req("--scenario", "scenario slug, e.g. bar1_cw"), _req("--out", ".npz")],
    ),
    "avoid-tau": (
        "dpm.avoid",
        "the closed loop's tau (and random's rate) chosen on the validation runs",
        [
            PARAMS,
            _req("--runs", "validation runs .npz, every controller's", nargs="+"),
            _req("--out", "choice .json"),
            _req("--sweep", "avoid_sweep.csv"),
        ],
    ),
    "avoid-report": (
        "dpm.avoid",
        "closed-loop controllers against the uncontrolled arm: avoid.csv and the trade-off",
        [
            PARAMS,
            _SEED,
            _req("--runs", "test runs .npz, .../{controller}/{scenario}/test.npz", nargs="+"),
            _req("--sweep", "avoid_sweep.csv of dpm avoid-tau"),
            _req("--choice", "choice .json of dpm avoid-tau"),
            _req("--table", "avoid.csv"),
            _req("--figure", "avoid_tradeoff.png"),
        ],
    ),
    "avoid-models": (
        "dpm.avoid",
        "the closed loop's PAMs on varied episodes, beside the constant-policy models",
        [
            PARAMS,
            _SEED,
            _req("--predictions", ".../predictions/<model>/<scenario>/{val,test}.npz", "+"),
            _req("--table", "avoid_models.csv"),
        ],
    ),
    "avoid-video": (
        "dpm.avoid",
        "one MP4 per closed-loop test episode: the frames, the candidate taken, the risks",
        [
            PARAMS,
            _req("--run", "a learned controller's test run .npz"),
            _req("--out", "the videos .mp4, one per episode", nargs="+"),
        ],
    ),
    "audit": (
        "dpm.audit",
        "walk an artifact's provenance back to the simulator and re-hash every file",
        [
            (("path",), {"help": "an artifact under results/"}),
            (("--json",), {"action": "store_true", "help": "machine-readable output"}),
            (("--configfile",), {"nargs": "*", "default": [], "help": "config overlays in use"}),
            (("--reproduce",), {"action": "store_true", "help": "rerun and compare bytes"}),
            (("--fix",), {"action": "store_true", "help": "print the command that rebuilds"}),
            (("--run",), {"action": "store_true", "help": "with --fix: run that command"}),
        ],
    ),
    "crate": (
        "dpm.crate",
        "a run's provenance as a Provenance Run Crate (RO-Crate) folder",
        [
            (("results",), {"help": "the run's results/ folder (its sidecars are read)"}),
            (("out",), {"help": "the crate folder to write (absent or empty)"}),
        ],
    ),
}
