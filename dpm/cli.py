"""`dpm <stage>`: parse the command line and dispatch to the stage's entry. Nothing else.

Every stage takes its own config section as JSON (`--params`), the global `--seed`, and explicit
input and output paths; dpm/stages.py declares each one. Bad input raises dpm.errors.InputError:
one line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from dpm.config import fill_from_configfile
from dpm.errors import InputError
from dpm.memory import keep_freed_memory
from dpm.recover import rebuild_hint
from dpm.stages import STAGES, by_command
from dpm.stagespec import CONFIGFILE, PARAMS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dpm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="STAGE")
    for spec in STAGES.values():
        p = sub.add_parser(spec.command, help=spec.help, description=spec.help)
        for flags, kwargs in spec.parser_arguments():
            if (flags, kwargs) == PARAMS:  # the section as JSON, or from the config's YAML
                group = p.add_mutually_exclusive_group(required=True)
                for opt_flags, opt_kwargs in (PARAMS, CONFIGFILE):
                    group.add_argument(*opt_flags, **opt_kwargs)
            else:
                p.add_argument(*flags, **kwargs)
    return parser


def without_configfile(words: list[str]) -> list[str]:
    """The command line without its --configfile option and the file names after it."""
    out, skipping = [], False
    for word in words:
        if word == "--configfile" or word.startswith("--configfile="):
            skipping = word == "--configfile"
            continue
        if skipping and not word.startswith("-"):
            continue
        skipping = False
        out.append(word)
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(format="%(message)s", level=logging.WARNING)  # one line a warning
    keep_freed_memory()  # every stage: see dpm/memory.py
    _, spec = by_command(args.command)
    run = getattr(importlib.import_module(spec.module), spec.function)
    try:
        if getattr(args, "params", "") is None:
            words = fill_from_configfile(args, args.command)
            if argv is None:  # record the command as --params JSON: it then stands alone
                sys.argv[1:] = without_configfile(sys.argv[1:]) + words
        if getattr(args, "seed", 0) is None:
            raise InputError("--seed: required with --params (or give --configfile)")
        rc = run(args)
        sys.stdout.flush()
    except InputError as exc:
        hint = "" if exc.artifact is None else rebuild_hint(exc.artifact)
        print(f"dpm {args.command}: error: {exc}{hint}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (`dpm audit --json | head`): stop quietly, as a shell tool does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
