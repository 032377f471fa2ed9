"""The workflow's shape for one config: which jobs exist and which files they read and write.

workflow/rules/common.smk builds one `Plan` at parse time and the rule files read it: the PAM grid
and its seeds, the HRI folds and grid, the learning curve's points, the closed loop's models, and
every final target. Plain Python on the config (no Snakemake, no torch: the workflow's startup
imports this), so a test can check the plan of any config without running Snakemake.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dpm.avoid.study import check_study, swept, test_episodes, train_of, warm_start_of
from dpm.config import pam_configurations
from dpm.errors import InputError
from dpm.hri.ceiling import VARIANTS as CEILING_VARIANTS
from dpm.hri.curve_points import check as curve_check
from dpm.hri.curve_points import point_name
from dpm.hri.curve_points import points as curve_points
from dpm.hri.curve_points import pool as curve_pool
from dpm.hri.folds import HELDOUT as HRI_HELDOUT
from dpm.hri.folds import SPLITS as HRI_SPLITS
from dpm.hri.folds import assign as hri_assign
from dpm.params import AVOID_ROLES, ROUND, round_base
from dpm.scenarios import episodes, splits, training

# The thesis' tables and figures (render.smk), each table with its caption.
TABLES = {
    "test": "Table 4.2: configurations on the test set",
    "train": "Table 4.1: configurations on the training set",
    "test_protocols": "Test set under every label x threshold protocol",
    "horizons": "Table 4.3: each predictor of the best configuration",
    "generalization": "Tables 4.4-4.6: generalization scenarios",
    "lead_times": "Fig. 4.11 as a table: lead times of each predictor per contact onset",
}
FIGURES = ("collision_example", "roc_horizons", "spikes", "anticipation", "saliency")
HRI_TABLES = ("train", "test", "horizons_D", "horizons_F", "subjects", "labels", "heldout")
HRI_TABLES += ("feints",)
HRI_FIGURES = ("approach", "ddm_score", "predictions", "ahead", "feint_alarms", "feint_curve")
# held-out kinds of people (beyond the thesis): simulated and evaluated, in no fold
HRI_EVAL_SPLITS = (*HRI_SPLITS, HRI_HELDOUT)
HRI_CEILINGS = CEILING_VARIANTS  # the ideal observer's rows of the HRI tables (dpm hri-ceiling)
CURVE_SCORED = ("val", "test")  # the learning curve scores every point on these HRI splits
AVOID_SPLITS = ("val", "test")  # the closed loop's PAMs are scored on these splits


class Plan:
    """Every job-shaping value of `config`. Raises InputError naming the key where the config
    asks for what cannot be built (fold sizes that do not add up, a curve point beyond the
    train fold, a closed-loop scenario missing from `scenarios:`)."""

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.config = config
        self.results = config["results"]
        # slug -> definition: the `scenarios:` section (docs/scenarios.md); training: those
        # with `train: true`, whose train and val splits train and select every PAM
        self.scenarios = config["scenarios"]
        self.training = training(self.scenarios)
        self.scenario_splits = [(s, sp) for s in self.scenarios for sp in splits(self.scenarios, s)]
        # grid names as the thesis writes them (ConvLSTM-SA-D, ConvGRU-F, ...), pam.extra's,
        # then the model baselines (pam.baselines: SA-only)
        pam = config["pam"]
        self.pam_configs = pam_configurations(pam) + pam.get("baselines", [])
        # the training seeds (pam.seeds; absent: the global seed). The first's models keep the
        # plain paths; each further seed s lives under a `seed{s}/` replicate folder
        self.seeds = pam.get("seeds", [config["seed"]])
        self.replicates = [""] + [f"seed{s}/" for s in self.seeds[1:]]
        self._hri(config["hri"], config["seed"])
        self._avoid(config["avoid"])

    def _hri(self, hri: Mapping[str, Any], seed: int) -> None:
        # the folds, a function of the config (results/hri/folds.json records them)
        self.hri_folds = hri_assign(hri, seed)
        self.hri_subjects = sorted(s for split in HRI_SPLITS for s in self.hri_folds[split])
        self.hri_folds[HRI_HELDOUT] = list(hri["heldout"])
        # the HRI grid's configurations, named as the thesis does (Tables 4.7 / 4.8)
        grid = hri["grid"]
        self.hri_configs = [
            "-".join([cell] + ([cond] if cond != "none" else []) + [mod])
            for cell in grid["cells"]
            for cond in grid["conditioning"]
            for mod in grid["modalities"]
        ] + list(hri.get("baselines", []))  # then the floor (hri.baselines: SA-only)
        # the learning curve (hri.curve): its points, its training pool (the train fold, then
        # the extra subjects it simulates)
        curve = hri["curve"]
        curve_check(curve, hri, self.hri_folds["train"])
        self.curve_configs = curve["configs"]
        self.curve_points = {point_name(n, s): (n, s) for n, s in curve_points(curve)}
        self.curve_pool = curve_pool(curve, hri, self.hri_folds["train"])
        self.curve_extra = [s for s in self.curve_pool if s not in self.hri_folds["train"]]

    def _avoid(self, avoid: Mapping[str, Any]) -> None:
        self.avoid = avoid
        self.avoid_scenario = avoid["scenario"]
        self.avoid_train = train_of(avoid)  # its PAMs' scenarios (avoid.train_scenarios)
        self.avoid_controllers = avoid["controllers"]
        self.avoid_test = avoid["test_scenarios"]
        check_study(avoid)  # a study overlay below its own minimum episodes: refused
        for slug in dict.fromkeys([self.avoid_scenario, *self.avoid_train, *self.avoid_test]):
            if slug not in self.scenarios:
                raise InputError(f"config key 'avoid': scenario '{slug}' is not in scenarios")
        # the PAMs the listed controllers use, and the bar experiment's models of the same
        # configurations (constant policy), scored on the varied episodes beside them
        self.avoid_used = [r for r in AVOID_ROLES if r in self.avoid_controllers]
        used = dict.fromkeys(avoid["models"][r] for r in self.avoid_used)
        self.avoid_scored = self.avoid_used + [
            f"constant/{c}" for c in used if c in self.pam_configs
        ]
        # whose test episodes are drawn: the plan-conditioned controller's
        self.avoid_video = "plan" if "plan" in self.avoid_controllers else None
        # DAgger-style rounds of the plan model (avoid.dagger): plan-r1 .. plan-rR, each with
        # its validation runs and choice; dpm avoid-keep picks the one the test runs use
        plan = "plan" in self.avoid_controllers
        self.avoid_rounds = int(avoid.get("dagger", {}).get("rounds", 0)) if plan else 0
        self.avoid_round_models = [f"plan-r{r}" for r in range(1, self.avoid_rounds + 1)]
        self.avoid_warm = warm_start_of(avoid)  # round r's model starts from round r-1's

    def res(self, path: str) -> str:
        """`path` inside this profile's results folder (config key `results`)."""
        return f"{self.results}/{path}"

    def replicate_seed(self, replicate: str) -> int:
        """The training seed of a replicate prefix ('' or 'seed{s}/')."""
        return int(replicate[4:-1]) if replicate else self.seeds[0]

    def predictions(self, configs=None, pairs=None, replicate: str = "") -> list[str]:
        """Predictions files of the given configs x (scenario, split) pairs (default: all) of
        one replicate (default: the first seed's)."""
        configs = self.pam_configs if configs is None else configs
        pairs = self.scenario_splits if pairs is None else pairs
        return [
            self.res(f"predictions/{replicate}{c}/{sc}/{sp}.npz")
            for c in configs
            for sc, sp in pairs
        ]

    def hri_predictions(self, splits=HRI_EVAL_SPLITS) -> list[str]:
        return [
            self.res(f"hri/predictions/{c}/{sp}.npz") for c in self.hri_configs for sp in splits
        ]

    def hri_ceiling_predictions(self, splits=HRI_EVAL_SPLITS) -> list[str]:
        """The ideal observer's predictions (dpm hri-ceiling), one folder a variant."""
        return [self.res(f"hri/predictions/{v}/{sp}.npz") for v in HRI_CEILINGS for sp in splits]

    def curve_sessions(self, point: str) -> list[str]:
        """A curve point's training sessions: the pool's first n (train fold, then extras)."""
        n, _ = self.curve_points[point]
        return [
            self.res(f"hri/{'curve/' if s in self.curve_extra else ''}subjects/{s}.npz")
            for s in self.curve_pool[:n]
        ]

    def curve_predictions(self) -> list[str]:
        return [
            self.res(f"hri/curve/predictions/{c}/{p}/{sp}.npz")
            for c in self.curve_configs
            for p in self.curve_points
            for sp in CURVE_SCORED
        ]

    def avoid_runs(self, split: str, round_: int = 0) -> list[str]:
        """The closed-loop runs of every controller: on avoid.scenario (val; `round_` r > 0:
        the plan controller's of round r, plan-r{r}), or on each test scenario (test)."""
        if split == "val":
            pairs = [(self.avoid_scenario, "val")]
        else:
            pairs = [(s, "test") for s in self.avoid_test]
        mine = {"plan": f"plan-r{round_}"} if round_ else {}
        return [
            self.res(f"avoid/runs/{mine.get(c, c)}/{sc}/{sp}.npz")
            for c in self.avoid_controllers
            for sc, sp in pairs
        ]

    def avoid_round(self, r: int, key: str) -> str:
        """Round r's plan model, validation choice or sweep (round 0: the first plan model's)."""
        if r == 0:
            first = {"model": "avoid/models/plan.safetensors", "choice": "avoid/choice.json",
                     "sweep": "tables/avoid_sweep.csv"}  # fmt: skip
            return self.res(first[key])
        rounds = {"model": f"avoid/models/plan-r{r}.safetensors",
                  "choice": f"avoid/rounds/choice-r{r}.json",
                  "sweep": f"avoid/rounds/sweep-r{r}.csv"}  # fmt: skip
        return self.res(rounds[key])

    def avoid_rounds_of(self, key: str) -> list[str]:
        """Every round's (0..R) model, choice or sweep, for dpm avoid-keep."""
        return [self.avoid_round(r, key) for r in range(self.avoid_rounds + 1)]

    def avoid_choice(self) -> str:
        """The choice the test runs and the report read: the kept round's with rounds."""
        return self.res("avoid/choice-kept.json" if self.avoid_rounds else "avoid/choice.json")

    def avoid_sweep(self) -> str:
        return self.res("avoid/sweep-kept.csv" if self.avoid_rounds else "tables/avoid_sweep.csv")

    def avoid_inputs(self, controller: str, test: bool = False) -> dict[str, str]:
        """What a controller's run reads: its PAM (learned; a round's plan-r{r} its own; the
        plan test runs with rounds the kept one's), the DDM (reactive); a test run also the
        validation choice where the controller has a setting (tau, rate)."""
        if controller == "plan" and test and self.avoid_rounds:
            inputs = {"model": self.res("avoid/models/plan-kept.safetensors")}
        elif round_base(controller) in AVOID_ROLES:
            inputs = {"model": self.res(f"avoid/models/{controller}.safetensors")}
        elif controller == "reactive":
            inputs = {
                "ddm": self.res("models/ddm.safetensors"),
                "thresholds": self.res("labels/thresholds.json"),
            }
        else:
            inputs = {}
        if test and swept(controller, self.avoid) is not None:
            inputs["choice"] = self.avoid_choice()
        return inputs

    def avoid_training(self, split: str, kind: str = "data") -> list[str]:
        """The varied episodes (kind data) or their labels of `split` that train the closed
        loop's PAMs: one file of each training scenario (avoid.train_scenarios)."""
        return [self.res(f"avoid/{kind}/{sc}/{split}.npz") for sc in self.avoid_train]

    def avoid_branches(self, role: str = "plan") -> dict[str, list[str]]:
        """The counterfactual branches a PAM also trains on, of each training scenario: the
        varied policy's (where avoid.branches is set) and, for round r's plan-r{r}, rounds
        1..r's."""
        names = ["branches"] if "branches" in self.avoid else []
        match = ROUND.match(role)
        names += [f"branches-r{r}" for r in range(1, int(match[2]) + 1)] if match else []
        if not names:
            return {}
        return {
            "branches": [f for n in names for f in self.avoid_training(n)],
            "branch_labels": [f for n in names for f in self.avoid_training(n, "labels")],
        }

    def avoid_pam_inputs(self, role: str) -> dict[str, Any]:
        """What a closed-loop PAM trains on beyond its varied episodes: its branches
        (avoid_branches) and, for round r's plan-r{r} under avoid.dagger.warm_start, the model
        it continues from (round r-1's)."""
        inputs: dict[str, Any] = dict(self.avoid_branches(role))
        match = ROUND.match(role)
        if match and self.avoid_warm:
            inputs["init"] = self.avoid_round(int(match[2]) - 1, "model")
        return inputs

    def avoid_model(self, model: str) -> str:
        """A scored model's file: a closed-loop role's, or the bar experiment's (constant/...)."""
        if model.startswith("constant/"):
            return self.res(f"models/pam/{model.split('/', 1)[1]}.safetensors")
        return self.res(f"avoid/models/{model}.safetensors")

    def video_inputs(self, name: str) -> dict[str, Any]:
        """What the video rule of a scenario (name: its slug) or of the HRI test subjects
        ("hri") reads: the data and labels it draws, and the predictions that choose the model
        (every configuration on the primary training scenario's val, or on the HRI validation
        subjects) beside those it draws."""
        if name == "hri":
            return {
                "data": [self.res(f"hri/data/{sp}.npz") for sp in HRI_SPLITS],
                "labels": [self.res(f"hri/labels/{sp}.npz") for sp in HRI_SPLITS],
                "predictions": self.hri_predictions(("val", "test")),
            }
        return {
            "data": self.res(f"data/{name}/test.npz"),
            "labels": self.res(f"labels/{name}/test.npz"),
            "predictions": self.predictions(pairs=[(self.training[0], "val"), (name, "test")]),
        }

    def videos(self, name: str) -> list[str]:
        """The videos of a scenario's test episodes, or of the HRI test subjects ("hri")."""
        return self.hri_videos() if name == "hri" else self.scenario_videos(name)

    def scenario_videos(self, scenario: str) -> list[str]:
        """One video per test episode of `scenario`."""
        n = episodes(self.scenarios[scenario], self.config["simulate"]["episodes"], "test")
        return [self.res(f"videos/{scenario}/ep{e:02d}.mp4") for e in range(n)]

    def hri_videos(self) -> list[str]:
        """One video per HRI test subject."""
        return [self.res(f"videos/hri/{s}.mp4") for s in self.hri_folds["test"]]

    def avoid_videos(self) -> list[str]:
        """One video per test episode of avoid.scenario, of the plan-conditioned controller."""
        if self.avoid_video is None:
            return []
        n = (
            test_episodes(self.avoid["episodes"], self.avoid_scenario)
            if self.avoid_scenario in self.avoid_test
            else 0
        )
        return [self.res(f"videos/avoid/{self.avoid_video}/ep{e:02d}.mp4") for e in range(n)]

    @property
    def seeds_table(self) -> bool:
        """More than one of pam.seeds (configs/seeds.yaml): seeds.csv too."""
        return len(self.seeds) > 1

    def page_tables(self) -> list[str]:
        """The tables results.md shows, in this order: the bar experiment's, the HRI
        experiment's, the closed loop's."""
        tables = [*TABLES, "labels", "ddm_grid"] + (["seeds"] if self.seeds_table else [])
        hri = [f"hri_{t}" for t in HRI_TABLES] + ["hri_visibility"]
        rounds = ["avoid_rounds"] if self.avoid_rounds else []
        return tables + hri + ["avoid", "avoid_sweep", *rounds, "avoid_models"]

    def targets(self) -> list[str]:
        """Every final artifact: the target rule `all` asks for these."""
        res = self.res
        out = [res("tables/test.csv")]
        for name in ("babble_coverage", "babble_end_effector", "perturbation_score"):
            out.append(res(f"figures/{name}.png"))
        out += [res(f"figures/scene_{s}.png") for s in self.scenarios]
        out += [res("tables/ddm_grid.csv"), res("tables/labels.csv")]
        # the render rules' tables and figures, and results.md
        out += [res(f"tables/{t}.csv") for t in TABLES]
        out += [res(f"figures/{f}.png") for f in FIGURES] + [res("results.md")]
        out += [res("tables/seeds.csv")] if self.seeds_table else []
        out += [res(f"tables/hri_{t}.csv") for t in HRI_TABLES]
        out += [res("tables/hri_visibility.csv")]
        out += [res(f"figures/hri_{f}.png") for f in HRI_FIGURES]
        out += [v for sc in self.scenarios for v in self.scenario_videos(sc)]
        out += self.hri_videos()
        out += [res("tables/avoid.csv"), res("tables/avoid_models.csv")]
        out += [res("tables/avoid_rounds.csv")] if self.avoid_rounds else []
        return out + [res("figures/avoid_tradeoff.png"), *self.avoid_videos()]
