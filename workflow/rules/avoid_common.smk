# Helpers of avoid.smk: the closed loop's scenario, controllers, models and the params its rules
# pass (dpm.params.avoid_stage_params, which `dpm audit` checks the sidecars against).
from dpm.params import AVOID_ROLES, avoid_stage_params

AVOID = config["avoid"]
AVOID_SCENARIO = AVOID["scenario"]
AVOID_CONTROLLERS = AVOID["controllers"]
AVOID_TEST = AVOID["test_scenarios"]
for _slug in [
    AVOID_SCENARIO,
    *AVOID_TEST,
]:  # one line naming the key, as common.smk's check
    if _slug not in config["scenarios"]:
        sys.stderr.write(
            f"dpm: error: config key 'avoid': scenario '{_slug}' is not in scenarios\n"
        )
        sys.exit(2)


def avoid_params(stage, scenario=None, role=None):
    return json.dumps(avoid_stage_params(config, stage, scenario, role), sort_keys=True)


def avoid_inputs(wildcards):
    """What a controller's run reads: its PAM (learned), the DDM (reactive)."""
    c = wildcards.controller
    if c in AVOID_ROLES:
        return {"model": res(f"avoid/models/{c}.safetensors")}
    if c == "reactive":
        return {
            "ddm": res("models/ddm.safetensors"),
            "thresholds": res("labels/thresholds.json"),
        }
    return {}


def avoid_branch_inputs(wildcards):
    """The counterfactual branches a PAM also trains on (where avoid.branches is set)."""
    if "branches" not in AVOID:
        return {}
    return {
        "branches": res(f"avoid/data/{AVOID_SCENARIO}/branches.npz"),
        "branch_labels": res(f"avoid/labels/{AVOID_SCENARIO}/branches.npz"),
    }


def avoid_branch_flags(wildcards, input):
    """train-pam's --train-branches / --train-branch-labels, where there are branches."""
    if "branches" not in input.keys():
        return ""
    return (
        f"--train-branches {input.branches} --train-branch-labels {input.branch_labels}"
    )


def avoid_test_inputs(wildcards):
    """A test run also reads the validation choice when it has a setting (tau, rate)."""
    inputs = avoid_inputs(wildcards)
    if wildcards.controller in (*AVOID_ROLES, "random"):
        inputs["choice"] = res("avoid/choice.json")
    return inputs


def avoid_flags(wildcards, input):
    """The run's --model / --ddm / --thresholds / --choice flags."""
    return " ".join(
        f"--{k} {v}"
        for k, v in input.items()
        if k in ("model", "ddm", "thresholds", "choice")
    )


def avoid_runs(split):
    pairs = (
        [(AVOID_SCENARIO, "val")]
        if split == "val"
        else [(s, "test") for s in AVOID_TEST]
    )
    return [
        res(f"avoid/runs/{c}/{sc}/{sp}.npz")
        for c in AVOID_CONTROLLERS
        for sc, sp in pairs
    ]


# the PAMs the listed controllers use, and the bar experiment's models of the same
# configurations (constant policy), scored on the varied episodes beside them
AVOID_USED = [r for r in AVOID_ROLES if r in AVOID_CONTROLLERS]
AVOID_CONSTANT = [
    f"constant/{c}"
    for c in dict.fromkeys(AVOID["models"][r] for r in AVOID_USED)
    if c in pam_configs()
]
AVOID_SCORED = [*AVOID_USED, *AVOID_CONSTANT]


def avoid_model(wildcards):
    """A scored model's file: a closed-loop role's, or the bar experiment's (constant/...)."""
    name = wildcards.model
    if name.startswith("constant/"):
        return res(f"models/pam/{name.split('/', 1)[1]}.safetensors")
    return res(f"avoid/models/{name}.safetensors")


AVOID_VIDEO = (
    "plan" if "plan" in AVOID_CONTROLLERS else None
)  # whose test episodes are drawn


def avoid_videos():
    """One video per test episode of avoid.scenario, of the plan-conditioned controller."""
    if AVOID_VIDEO is None:
        return []
    n = AVOID["episodes"]["test"] if AVOID_SCENARIO in AVOID_TEST else 0
    return [res(f"videos/avoid/{AVOID_VIDEO}/ep{e:02d}.mp4") for e in range(n)]


def avoid_targets():
    """The closed loop's tables, figure and videos (all_targets() includes them)."""
    return [
        res("tables/avoid.csv"),
        res("tables/avoid_models.csv"),
        res("figures/avoid_tradeoff.png"),
        *avoid_videos(),
    ]
