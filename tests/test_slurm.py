"""The tiny profile through a real one-node Slurm cluster on localhost.

Starts munged, slurmctld and slurmd (tests/slurm_cluster.py), checks a plain sbatch job, then
runs the whole tiny DAG with `--workflow-profile profiles/slurm` in a throwaway copy of the
project and checks that every job went through sbatch (the controller's log records each job id
submitted and completed), then runs the same DAG locally in the same folder and compares:
every artifact byte for byte, every provenance sidecar except its timings. The daemons are
stopped by their PIDs. Needs root and Debian's slurm-wlm + munge (installed when missing);
skips with the reason otherwise. Run with `make test-slurm` (see docs/cluster.md).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from slurm_cluster import Cluster, client_visible, ensure_slurm
from workflow_helpers import (
    RESULTS,
    TINY,
    artifacts,
    copy_project,
    env_for,
    job_stats,
    workflow_rules,
)

# The quick checks (cluster up, one sbatch job, two DAG jobs through the profile: about a minute)
# also run inside `make test` where CI=true and we are root (docs/cluster.md): there they lose
# the `slurm` marker that `addopts = -m 'not slurm'` deselects. `make test-slurm` runs them all.
IN_CI = os.environ.get("CI") == "true" and os.geteuid() == 0


def smoke(test):
    return test if IN_CI else pytest.mark.slurm(test)


PROFILE = "profiles/slurm"
# Sidecar fields that differ between two runs of the same job by design (docs/architecture.md,
# Conventions).
VOLATILE = {"started", "ended", "wall_s", "cpu_s", "max_rss_mb", "host"}
SUBMITTED = re.compile(
    r"has been submitted with SLURM jobid (\d+) \(log: \S*/slurm_logs/rule_(\w+)/"
)


def test_the_local_tests_hide_a_slurm_client(request):
    """`make test` (-m 'not slurm') puts stand-ins for the client that fail at once first on PATH
    (conftest.py): where one is installed and no controller answers, the executor plugin's probe
    costs every snakemake start 9-10 s. `client_visible` takes them off for the cluster's tests."""
    if "not slurm" not in (request.config.option.markexpr or ""):
        pytest.skip("the Slurm tests are selected: the client is not hidden")
    res = subprocess.run(["scontrol", "ping"], capture_output=True, text=True)
    assert res.returncode != 0 and "hidden from the local tests" in res.stderr
    with client_visible():
        found = shutil.which("scontrol")
        assert found is None or "dpm-no-slurm-" not in found


@pytest.fixture(scope="module")
def cluster():
    # `make test` hides the client from the local tests (conftest.py); these need it.
    with client_visible():
        yield from _cluster()


def _cluster():
    reason = ensure_slurm()
    if reason:
        pytest.skip(reason)
    # Not under pytest's tmp_path: that is mode 700 and munged (user munge) must traverse it.
    state = Path(tempfile.mkdtemp(prefix="dpm-slurm-"))
    cluster = Cluster(state).start()
    pids = {name: p.pid for name, p in cluster.procs.items()}
    try:
        yield cluster
    finally:
        cluster.stop()
    alive = [f"{n}={pid}" for n, pid in pids.items() if Path(f"/proc/{pid}").exists()]
    assert not alive, f"daemons still running after stop: {alive}"
    shutil.rmtree(state, ignore_errors=True)


@smoke
def test_sbatch_runs_a_job(cluster, tmp_path):
    out = tmp_path / "job.out"
    res = subprocess.run(
        [
            "sbatch",
            "--parsable",
            "--wait",
            "-o",
            str(out),
            "--wrap",
            "echo job=$SLURM_JOB_ID node=$SLURMD_NODENAME; srun echo step=ok",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr + cluster.logs()
    jobid = res.stdout.strip().split(";")[0]
    assert out.read_text().split() == [f"job={jobid}", f"node={cluster.host}", "step=ok"]
    assert f"_job_complete: JobId={jobid} WEXITSTATUS 0" in cluster.ctld_log()


def fit_profile(project: Path, mem_mb: int) -> None:
    """Clamp the copied profile's mem_mb to the node: a cluster node is bigger than a test box."""
    path = project / PROFILE / "config.yaml"
    prof = yaml.safe_load(path.read_text())
    budget = mem_mb // 2  # two jobs side by side, like the local -j2 run
    for res in [prof["default-resources"], *prof.get("set-resources", {}).values()]:
        if "mem_mb" in res:
            res["mem_mb"] = min(int(res["mem_mb"]), budget)
    path.write_text(yaml.safe_dump(prof, sort_keys=False))


def run(project: Path, *args: str, timeout: float) -> subprocess.CompletedProcess:
    # --configfile last: it swallows every following word, targets included.
    res = subprocess.run(
        ["snakemake", *args, "--configfile", TINY],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert res.returncode == 0, (
        f"snakemake {' '.join(args)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-6000:]}"
    )
    return res


def planned_jobs(project: Path, targets: list[str]) -> dict[str, int]:
    """Jobs per rule of a dry run of `targets`, without the localrule `all`."""
    return job_stats(run(project, "-n", "-j2", *targets, timeout=300).stdout)


def sidecar_diff(a: Path, b: Path) -> list[str]:
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    keys = (set(ja) | set(jb)) - VOLATILE
    return sorted(k for k in keys if ja.get(k) != jb.get(k))


def slurm_then_local(cluster, project: Path, targets: list[str]) -> dict:
    """Run `targets` (default: the whole DAG) through Slurm, then locally; compare the two."""
    fit_profile(project, cluster.mem_mb)
    plan = planned_jobs(project, targets)
    assert plan, f"the tiny DAG plans no jobs for {targets or 'all'}"
    # Same thread counts in both runs (the profile's set-threads, if any): the project promises
    # byte-identical artifacts for the same config and thread count, not across thread counts.
    prof = yaml.safe_load((project / PROFILE / "config.yaml").read_text())
    threads = [f"{r}={n}" for r, n in prof.get("set-threads", {}).items()]

    t0 = time.monotonic()
    res = run(project, "--workflow-profile", PROFILE, *targets, timeout=1200)
    slurm_s = time.monotonic() - t0
    out = res.stdout + res.stderr
    jobs = SUBMITTED.findall(out)
    per_rule = Counter(rule for _, rule in jobs)
    # Every planned job went to sbatch (only `all`, a localrule, runs in snakemake itself) ...
    assert dict(per_rule) == plan, f"sbatch submissions {dict(per_rule)} != planned {plan}"
    # ... and the controller saw each of those job ids submitted and finished with exit 0.
    ctld = cluster.ctld_log()
    for jobid, rule in jobs:
        assert f"_slurm_rpc_submit_batch_job: JobId={jobid} " in ctld, (rule, jobid)
        assert f"_job_complete: JobId={jobid} WEXITSTATUS 0" in ctld, (rule, jobid)
    on_slurm = artifacts(project)
    slurm_results = project / f"{RESULTS}.slurm"
    shutil.move(project / RESULTS, slurm_results)

    t0 = time.monotonic()
    set_threads = ["--set-threads", *threads] if threads else []
    run(project, "-j2", *set_threads, *targets, timeout=1200)
    local_s = time.monotonic() - t0
    local = artifacts(project)

    assert sorted(on_slurm) == sorted(local)
    differ = [name for name in local if local[name] != on_slurm[name]]
    assert not differ, f"artifacts differ between the slurm and the local run: {differ}"
    sides = sorted(
        p.relative_to(project / RESULTS) for p in (project / RESULTS).rglob("*.prov.json")
    )
    assert sides == sorted(
        p.relative_to(slurm_results) for p in slurm_results.rglob("*.prov.json")
    )
    drift = {}
    for rel in sides:
        keys = sidecar_diff(project / RESULTS / rel, slurm_results / rel)
        if keys:
            drift[str(rel)] = keys
    assert not drift, f"provenance differs beyond timings and host: {drift}"
    report = {
        "targets": targets or ["all"],
        "sbatch_jobs": len(jobs),
        "slurm_s": round(slurm_s, 1),
        "local_s": round(local_s, 1),
        "artifacts": len(local),
        "sidecars": len(sides),
        "per_rule": dict(per_rule),
    }
    print(f"slurm test: {json.dumps(report)}")
    return report


@smoke
def test_profile_runs_first_jobs_through_slurm(cluster, tmp_path):
    """A slice of the real DAG (babble and one simulation) via the profile: about a minute."""
    targets = [f"{RESULTS}/data/babble.npz", f"{RESULTS}/data/bar1_ccw/test.npz"]
    slurm_then_local(cluster, copy_project(tmp_path / "project"), targets)


@pytest.mark.slurm
def test_tiny_profile_through_slurm_matches_local(cluster, tmp_path):
    """The whole tiny DAG: about 9 minutes on 2 cores (make test-slurm only)."""
    project = copy_project(tmp_path / "project")
    report = slurm_then_local(cluster, project, [])
    # every rule of `all`'s DAG went through sbatch (the local target `all` aside): not
    # seeds_table (several pam.seeds only) nor the HRI learning curve's rules
    # (tables/hri_curve.csv, built on request: workflow/rules/hri_curve.smk)
    rules = {r for r in workflow_rules(project) if not r.startswith("hri_curve")}
    rules -= {"seeds_table"}
    assert set(report["per_rule"]) == rules, (report["per_rule"], sorted(rules))
