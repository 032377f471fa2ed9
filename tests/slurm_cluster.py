"""A throw-away one-node Slurm cluster on localhost, for tests/test_slurm.py and manual tries.

Debian's slurm-wlm 22.05 + munge, as root. Everything lives in one state folder except
/etc/slurm/slurm.conf: the slurm executor plugin's job step strips SLURM_CONF before its inner
`srun`, so the config has to sit at the compiled-in path (an existing file is backed up and put
back on teardown). The daemons run in the foreground as our children, so they are stopped by
their own PIDs and nothing else on the machine is touched.

    python tests/slurm_cluster.py up /tmp/dpm-slurm     # prints the PIDs, leaves it running
    python tests/slurm_cluster.py down /tmp/dpm-slurm   # stops exactly those PIDs
"""

from __future__ import annotations

import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

SLURM_CONF = Path("/etc/slurm/slurm.conf")
BACKUP = SLURM_CONF.with_name("slurm.conf.dpm-backup")
BINARIES = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "srun")
PACKAGES = ("slurm-wlm", "munge")
CLIENT = ("scontrol", "sinfo", "sacct", "squeue", "sbatch", "scancel", "srun")
# The folder of stand-ins that hide the client (hide_client), recorded for client_visible.
HIDDEN = "DPM_TESTS_SLURM_HIDDEN"


def hide_client() -> Path:
    """Put commands of the client's names that fail at once first on PATH.

    Where a Slurm client is installed but no controller answers, every snakemake start waits
    9-10 s: its Slurm executor plugin runs `scontrol show config` when it is imported, and
    scontrol retries the controller. Tests of the local executor need no client. Returns the
    folder (the caller removes it); `client_visible` undoes the hiding for a cluster's tests."""
    shims = Path(tempfile.mkdtemp(prefix="dpm-no-slurm-"))
    for name in CLIENT:
        shim = shims / name
        shim.write_text(f"#!/bin/sh\necho '{name}: hidden from the local tests' >&2\nexit 1\n")
        shim.chmod(0o755)
    os.environ["PATH"] = f"{shims}{os.pathsep}{os.environ['PATH']}"
    os.environ[HIDDEN] = str(shims)
    return shims


@contextmanager
def client_visible() -> Iterator[None]:
    """The real client on PATH inside the block (a no-op where hide_client was not called)."""
    shims = os.environ.get(HIDDEN)
    if not shims:
        yield
        return
    before = os.environ["PATH"]
    os.environ["PATH"] = os.pathsep.join(d for d in before.split(os.pathsep) if d != shims)
    try:
        yield
    finally:
        os.environ["PATH"] = before


def missing_binaries() -> list[str]:
    return [b for b in BINARIES if shutil.which(b) is None and not Path("/usr/sbin", b).exists()]


def ensure_slurm(install: bool = True) -> str | None:
    """None when a cluster can be started here, else the reason why not (a skip message)."""
    if os.geteuid() != 0:
        return "needs root (starts munged, slurmctld and slurmd and writes /etc/slurm)"
    if not missing_binaries():
        return None
    if not install or shutil.which("apt-get") is None:
        return f"slurm not installed ({', '.join(missing_binaries())} missing) and no apt-get"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    cmd = ["apt-get", "install", "-y", "-q", *PACKAGES]
    for attempt in (cmd, ["apt-get", "update", "-q"], cmd):
        try:
            res = subprocess.run(attempt, env=env, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"cannot install {' '.join(PACKAGES)}: {exc}"
        if attempt is cmd and res.returncode == 0 and not missing_binaries():
            return None
    tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["?"]
    return f"cannot install {' '.join(PACKAGES)} with apt-get: {tail[0]}"


def _sbin(name: str) -> str:
    return shutil.which(name) or str(Path("/usr/sbin", name))


def node_resources() -> tuple[int, int]:
    """(CPUs, RealMemory MB) as `slurmd -C` sees them; slurm.conf must not claim more."""
    out = subprocess.run([_sbin("slurmd"), "-C"], capture_output=True, text=True, check=True)
    fields = dict(kv.split("=", 1) for kv in out.stdout.split() if "=" in kv)
    return int(fields["CPUs"]), int(fields["RealMemory"])


def slurm_conf(state: Path, host: str, cpus: int, mem_mb: int) -> str:
    # The plugin set that works without cgroups or slurmdbd (observed on Slurm 22.05 in a
    # container); MinJobAge=300 keeps finished jobs visible to `squeue` long enough for the
    # executor's squeue status check (it needs MinJobAge >= 3 x its initial interval).
    return f"""\
ClusterName=dpmtest
SlurmctldHost={host}
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={state}/munge/munge.socket
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
AccountingStorageType=accounting_storage/none
MinJobAge=300
ReturnToService=2
SlurmctldPidFile={state}/slurmctld.pid
SlurmdPidFile={state}/slurmd.pid
SlurmctldLogFile={state}/log/slurmctld.log
SlurmdLogFile={state}/log/slurmd.log
SlurmctldDebug=debug
SlurmdDebug=info
StateSaveLocation={state}/ctld
SlurmdSpoolDir={state}/spool
NodeName={host} CPUs={cpus} RealMemory={mem_mb} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
"""


class Cluster:
    """munged + slurmctld + slurmd, started as children; use as a context manager."""

    def __init__(self, state: Path) -> None:
        self.state = Path(state)
        self.procs: dict[str, subprocess.Popen] = {}
        self.host = socket.gethostname()
        self.cpus, self.mem_mb = 0, 0

    # -- start -------------------------------------------------------------------------------
    def _munge(self) -> None:
        mdir = self.state / "munge"
        mdir.mkdir(parents=True, exist_ok=True)
        munge = pwd.getpwnam("munge")
        key = mdir / "munge.key"
        subprocess.run([_sbin("mungekey"), "-c", "-f", "-k", str(key)], check=True)
        for p in (mdir, key):
            os.chown(p, munge.pw_uid, munge.pw_gid)
        key.chmod(0o600)
        mdir.chmod(0o755)  # clients (root, slurmstepd) must reach the socket
        cmd = [
            _sbin("munged"),
            "-F",
            f"--key-file={key}",
            f"--socket={mdir}/munge.socket",
            f"--pid-file={mdir}/munged.pid",
            f"--log-file={mdir}/munged.log",
            f"--seed-file={mdir}/munged.seed",
        ]
        self._spawn("munged", cmd, user=munge.pw_uid, group=munge.pw_gid)
        self._wait_for(lambda: (mdir / "munge.socket").exists(), "munged socket", 15)

    def _spawn(self, name: str, cmd: list[str], **kw: object) -> None:
        log = open(self.state / "log" / f"{name}.out", "ab")
        self.procs[name] = subprocess.Popen(
            cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            extra_groups=[] if "user" in kw else None,
            **kw,
        )
        log.close()

    def _wait_for(self, ok, what: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            dead = [n for n, p in self.procs.items() if p.poll() is not None]
            if dead:
                raise RuntimeError(
                    f"{', '.join(dead)} exited while waiting for {what}:\n" + self.logs()
                )
            if ok():
                return
            time.sleep(0.3)
        raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {what}:\n" + self.logs())

    def start(self) -> Cluster:
        for sub in ("log", "ctld", "spool"):
            (self.state / sub).mkdir(parents=True, exist_ok=True)
        self.state.chmod(0o755)  # munged runs as munge and must traverse this folder
        self.cpus, self.mem_mb = node_resources()
        SLURM_CONF.parent.mkdir(parents=True, exist_ok=True)
        if SLURM_CONF.exists() and not BACKUP.exists():
            SLURM_CONF.rename(BACKUP)
        SLURM_CONF.write_text(slurm_conf(self.state, self.host, self.cpus, self.mem_mb))
        try:
            self._munge()
            conf = ["-f", str(SLURM_CONF)]
            self._spawn("slurmctld", [_sbin("slurmctld"), "-D", "-c", "-i", *conf])
            self._wait_for(lambda: self._cmd_ok(["scontrol", "ping"], "UP"), "slurmctld", 30)
            self._spawn("slurmd", [_sbin("slurmd"), "-D", *conf])
            self._wait_for(self._node_idle, f"node {self.host} idle", 60)
        except BaseException:
            self.stop()
            raise
        self._write_pids()
        return self

    def _cmd_ok(self, cmd: list[str], needle: str) -> bool:
        res = subprocess.run(cmd, capture_output=True, text=True)
        return res.returncode == 0 and needle in res.stdout

    def _node_idle(self) -> bool:
        res = subprocess.run(["sinfo", "-h", "-N", "-o", "%T"], capture_output=True, text=True)
        return res.returncode == 0 and res.stdout.strip().startswith("idle")

    def _write_pids(self) -> None:
        pids = {n: p.pid for n, p in self.procs.items()}
        (self.state / "pids.json").write_text(json.dumps(pids))

    # -- use ---------------------------------------------------------------------------------
    def ctld_log(self) -> str:
        path = self.state / "log" / "slurmctld.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def logs(self, lines: int = 15) -> str:
        out = []
        for path in sorted((self.state / "log").glob("*")) + [self.state / "munge/munged.log"]:
            if path.exists():
                tail = path.read_text(errors="replace").splitlines()[-lines:]
                out.append(f"--- {path}\n" + "\n".join(tail))
        return "\n".join(out)

    # -- stop --------------------------------------------------------------------------------
    def stop(self) -> None:
        if "slurmctld" in self.procs and self.procs["slurmctld"].poll() is None:
            # Jobs left over from a failed test: their slurmstepd would outlive slurmd.
            subprocess.run(["scancel", "--user", "root"], capture_output=True, timeout=30)
        for name in ("slurmd", "slurmctld", "munged"):
            if name in self.procs:
                stop_pid(self.procs[name].pid, proc=self.procs[name])
        self.procs.clear()
        restore_conf()

    def __enter__(self) -> Cluster:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def stop_pid(pid: int, proc: subprocess.Popen | None = None, grace: float = 15) -> None:
    """SIGTERM one PID, SIGKILL it after `grace` seconds; only that process."""
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    end = time.monotonic() + grace
    while time.monotonic() < end:
        if proc is not None and proc.poll() is not None:
            return
        if proc is None and not Path(f"/proc/{pid}").exists():
            return
        time.sleep(0.2)
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        return
    if proc is not None:
        proc.wait(5)


def restore_conf() -> None:
    if BACKUP.exists():
        BACKUP.replace(SLURM_CONF)
    elif SLURM_CONF.exists() and "ClusterName=dpmtest" in SLURM_CONF.read_text():
        SLURM_CONF.unlink()


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("up", "down"):
        print(__doc__.strip().splitlines()[-2:], file=sys.stderr)
        return 2
    state = Path(argv[1])
    if argv[0] == "up":
        reason = ensure_slurm()
        if reason:
            print(f"slurm_cluster: {reason}", file=sys.stderr)
            return 2
        cluster = Cluster(state).start()
        print(json.dumps({n: p.pid for n, p in cluster.procs.items()}))
        return 0
    pids = json.loads((state / "pids.json").read_text())
    for name in ("slurmd", "slurmctld", "munged"):
        if name in pids:
            stop_pid(pids[name])
    restore_conf()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
