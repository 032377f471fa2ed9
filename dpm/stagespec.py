"""The shape of a stage's declaration (dpm/stages.py holds the table of them): its command,
entry function, arguments, config section and the keys of that section it reads; and the
argparse pieces and key groups several stages share.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

Argument = tuple[tuple[str, ...], dict[str, Any]]  # argparse flags and keyword arguments

PARAMS: Argument = (("--params",), {"help": "the stage's config section, as JSON"})
CONFIGFILE: Argument = (
    ("--configfile",),
    {
        "nargs": "+",
        "metavar": "YAML",
        "help": "instead of --params: the stage's section of config.yaml overlaid with these files",
    },
)
SEED: Argument = (
    ("--seed",),
    {"type": int, "help": "the config's global seed (default with --configfile: its seed)"},
)
THREADS: Argument = (("--threads",), {"type": int, "default": 1, "help": "torch threads"})
BOOTSTRAP: Argument = (("--bootstrap",), {"default": "{}", "help": "evaluate.bootstrap as JSON"})


def req(flag: str, help_: str, nargs: str | None = None) -> Argument:
    """A required option (`nargs="+"`: one or more files)."""
    return (flag,), {"required": True, "help": help_, **({"nargs": nargs} if nargs else {})}


def opt(flag: str, help_: str, **kwargs: Any) -> Argument:
    """An optional option, default None unless given."""
    return (flag,), {"default": None, "help": help_, **kwargs}


@dataclass(frozen=True)
class StageSpec:
    """One `dpm` subcommand: see dpm/stages.py."""

    command: str  # the `dpm` subcommand
    entry: str  # "module:function" that runs it: function(args) -> exit code
    help: str
    arguments: tuple[Argument, ...]
    section: str | None = None  # the config section its --params come from (None: no --params)
    reads: tuple[str, ...] = ()  # the keys of that section it reads, nothing else
    # "one": the definition of the scenario it runs (params["scenario"], its slug included);
    # "all": every scenario's name and training flag (params["scenarios"], scenarios.catalogue)
    scenarios: str | None = None
    borrows: tuple[str, ...] = ()  # other sections' keys it reads, "section.key"
    optional: tuple[str, ...] = ()  # keys of `reads` a run may go without
    seeded: bool = False  # takes the global --seed

    @property
    def module(self) -> str:
        return self.entry.partition(":")[0]

    @property
    def function(self) -> str:
        return self.entry.partition(":")[2]

    def parser_arguments(self) -> tuple[Argument, ...]:
        """Its arguments as the CLI adds them: --params (or --configfile) and --seed first."""
        head = (PARAMS,) if self.section else ()
        return head + ((SEED,) if self.seeded else ()) + self.arguments


def stage(command: str, entry: str, help_: str, *arguments: Argument, **kw: Any) -> StageSpec:
    return StageSpec(command, entry, help_, arguments, **kw)


PAM_KEYS = (  # plan_steps, visual_norm: optional; absent, the thesis' params (and hash) unchanged
    *("window", "horizons", "pos_weight", "channels", "strides", "epochs", "batch_size", "lr"),
    *("dense", "sa_encoder", "sa_hidden", "patience", "mode", "sequence_length", "precision"),
    *("implementation", "augment", "plan_steps", "visual_norm"),
)
HRI_SESSION_KEYS = (
    *("subjects", "steps", "resolution", "feint_fraction", "divergence_steps", "state_noise"),
    *("force_range", "contact", "people", "timing", "heldout", "heldout_steps", "camera"),
    "arm_grey",
)
AVOID_KEYS = ("steps", "episodes", "test_scenarios", "horizon", "test_seed", "study")
AVOID_PER_CONTROLLER = (  # dpm.params.AVOID_READS
    *("taus", "random_rates", "candidates", "fixed", "rule", "lambdas", "ssm_distances"),
    "stream",
)
LABEL_KEYS = ("mc_passes", "quantile", "score")
