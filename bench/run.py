"""`make bench` = `python -m bench.run`: the benchmarks, side by side, one thread.

    python -m bench.run                        # simulate, train speed, streaming, DDM (+ MCC)
    python -m bench.run --only train streaming # a subset
    python -m bench.run --quick-data DIR       # MCC of reference vs fast on DIR's quick data
    python -m bench.run --e2e-from RUN         # a finished run's RUN/benchmarks/*.tsv only
    python -m bench.run --mcc-from A.json B.json  # merge MCC runs (e.g. reference and fast
                                               # run apart), with the paired differences
    python -m bench.run --isa avx2 ...         # as an AVX2-only CPU would (bench/isa.py)

Every benchmark writes bench/results/<name>.json (machine, date, command, numbers; ignored by
git) and a Markdown summary table to stdout and bench/results/summary.md; docs/performance.md
records the numbers. The MCC comparison trains three models on the quick profile's bar1_cw data
(minutes): it runs when --quick-data names a project directory holding results/data/bar1_cw
and results/labels/bar1_cw (or when ./results holds them).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from bench import isa, report  # noqa: E402
from dpm import hardware  # noqa: E402
from dpm.memory import keep_freed_memory  # noqa: E402

RESULTS = Path(__file__).parent / "results"
ALL = ("simulate", "train", "streaming", "ddm", "mcc")


def _module() -> str:
    """The bench module that runs (`python -m bench.X`): the command a result names."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return spec.name if spec is not None and spec.name else "bench.run"


def machine() -> dict[str, Any]:
    model = "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        model = next(
            (ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")),
            model,
        )
    except OSError:
        pass
    flags = hardware.cpu_flags()
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "amx_bf16": "amx_bf16" in flags,
        "avx512_bf16": "avx512_bf16" in flags,
        "isa": isa.banner(),
        "load_avg_at_start": os.getloadavg(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": " ".join([f"python -m {_module()}", *sys.argv[1:]]),
    }


def _save(name: str, result: dict[str, Any], meta: dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps({"machine": meta, **result}, indent=1))


def _merged_mcc(paths: list[Path]) -> dict[str, Any]:
    """The runs of several saved MCC comparisons (bench/results/train_mcc.json or
    bench.train.mcc's output) as one, in the order given; they must share their data (and
    their config, where they name it)."""
    runs: list[dict[str, Any]] = []
    data, config = None, None
    for path in paths:
        try:
            res = json.loads(path.read_text())
            data = res["data"] if data is None else data
            config = res.get("config") if config is None else config
            if res["data"] != data or res.get("config", config) != config:
                _bad(f"{path}: another config or data than the files before it")
            if not all({"variant", "seed", "mcc"} <= set(r) for r in res["runs"]):
                _bad(f"{path}: a run without its variant, seed or mcc")
            runs += res["runs"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            _bad(f"{path}: not a saved MCC comparison ({err!r})")
    return {"config": config, "data": data, "runs": runs}


def _bad(message: str) -> None:
    """Bad input: one line naming it, exit code 2."""
    print(f"bench: {message}", file=sys.stderr)
    raise SystemExit(2)


def _has_quick(d: Path) -> bool:
    return all(
        (d / "results" / kind / "bar1_cw" / f"{s}.npz").is_file()
        for kind in ("data", "labels")
        for s in ("train", "val", "test")
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=ALL, help="run only these benchmarks")
    ap.add_argument("--quick-data", type=Path, help="project dir with the quick bar1_cw data")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="MCC comparison seeds")
    ap.add_argument(
        "--variants", nargs="+", help="MCC comparison variants (default: all of bench/train.py)"
    )
    ap.add_argument(
        "--e2e-from", type=Path, help="a finished run's results folder: its benchmarks; run nothing"
    )
    ap.add_argument(
        "--mcc-from", type=Path, nargs="+", help="merge saved MCC runs (JSON); run nothing"
    )
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds per measurement")
    isa.add_argument(ap)
    args = ap.parse_args(argv)
    isa.apply(args.isa, "bench.run")
    torch.set_num_threads(1)
    keep_freed_memory()  # as every dpm stage runs (dpm/memory.py)
    meta = machine()
    sections: list[str] = []
    if args.mcc_from is not None:
        res = _merged_mcc(args.mcc_from)
        _save("train_mcc_merged", res, meta)
        sections.append(report.mcc(res))
    elif args.e2e_from is not None:
        from bench import e2e

        res = e2e.read(args.e2e_from)
        _save("e2e", res, meta)
        sections.append(report.e2e(res))
    else:
        todo = args.only or list(ALL)
        quick = args.quick_data or (Path.cwd() if _has_quick(Path.cwd()) else None)
        if "simulate" in todo:
            from bench import simulate

            res = {"runs": [simulate.measure(resolution=r, rounds=args.rounds) for r in (32, 64)]}
            _save("simulate", res, meta)
            sections.append(report.simulate(res))
        if "train" in todo:
            from bench import train

            res = {
                "runs": [
                    train.speed(arch, cell, rounds=args.rounds)
                    for arch in (train.THESIS, train.QUICK)
                    for cell in ("ConvLSTM", "ConvGRU")
                ]
            }
            _save("train_speed", res, meta)
            sections.append(report.train_speed(res))
        if "streaming" in todo:
            from bench import streaming

            res = {"runs": [streaming.measure(n) for n in ("ConvLSTM-SA-D", "ConvGRU-SA-D")]}
            _save("streaming", res, meta)
            sections.append(report.streaming(res))
        if "ddm" in todo:
            from bench import ddm

            res = ddm.measure(rounds=args.rounds)
            _save("ddm", res, meta)
            sections.append(report.ddm(res))
        if "mcc" in todo:
            if quick is None or not _has_quick(quick):
                sections.append(
                    "MCC comparison skipped: no quick bar1_cw data (build it with snakemake "
                    "-j2 results/labels/bar1_cw/{train,val,test}.npz results/data/bar1_cw/"
                    "test.npz, then --quick-data DIR)\n"
                )
            else:
                from bench import train

                variants = tuple(args.variants or train.VARIANTS)
                res = train.mcc(quick.resolve(), seeds=tuple(args.seeds), variants=variants)
                _save("train_mcc", res, meta)
                sections.append(report.mcc(res))
    text = report.header(meta) + "\n".join(sections)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
