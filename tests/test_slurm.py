"""Sweeps on SLURM, against a real single-node SLURM started for the tests.

The fixture installs Debian's SLURM (``liggghts-src-patch/sysdeps.sh slurm``: slurmctld,
slurmd, slurmdbd with MariaDB for sacct, munge), configures it in a temporary
directory on localhost and starts the daemons as root; on a machine where that is
impossible it fails, naming what is missing.  The outcome checked is the local
sweep's (tests/test_sweep.py): completed scenes, the failure recorded, a rerun
completing it; and a job killed by the scheduler being resubmitted and resumed.
"""
from __future__ import annotations

import math

import csv
import json
import os
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import h5py
import pytest

from sedtrans import engine, slurm
from sedtrans.scene import RunControl, Scene
from sedtrans.sweep import expand, load_spec, scene_dir

FIXED = {"density_ratio": 2.0, "length": 12.0, "bed_depth": 6.0, "column_depth": 4.0}
COMPLETED = {"steady", "not_steady"}
CONTROL = {"max_time": 14.0, "average_time": 6.0, "min_transient": 2.0, "segment_time": 4.0, "block_time": 0.5,
           "snapshot_interval": 1.0, "profile_interval": 0.5}
#: Seconds between squeue calls in the tests (a real sweep polls every 30 s).
POLL = 0.5
SYSDEPS = engine.repo_root() / "liggghts-src-patch" / "sysdeps.sh"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """The daemons of a single-node SLURM in ``root``, started in order, stopped in reverse."""

    def __init__(self, root: Path):
        self.root = root
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []
        self.env = dict(os.environ, SLURM_CONF=str(root / "slurm.conf"))

    def start(self, name: str, args: list[str], log: Path) -> None:
        fh = open(self.root / f"{name}.stdout", "w")
        proc = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=self.env, cwd=self.root)
        fh.close()
        self.procs.append((name, proc, log))

    def fail(self, what: str, name: str | None = None) -> None:
        tails = []
        for n, proc, log in self.procs:
            if name is None or n == name:
                for p in (log, self.root / f"{n}.stdout"):
                    if p.exists():
                        tails.append(f"--- {p.name} ({n}, {'running' if proc.poll() is None else 'exited ' + str(proc.returncode)}):\n"
                                     + "\n".join(p.read_text(errors="replace").splitlines()[-15:]))
        self.stop()
        pytest.fail(f"single-node SLURM for the tests: {what}\n" + "\n".join(tails), pytrace=False)

    def wait_for(self, what: str, name: str, check, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        proc = next(p for n, p, _ in self.procs if n == name)
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                self.fail(f"{name} exited with status {proc.returncode} before {what}", name)
            if check():
                return
            time.sleep(0.2)
        self.fail(f"{name}: no {what} within {timeout:.0f} s", name)

    def run(self, args, **kw) -> subprocess.CompletedProcess:
        return subprocess.run(args, capture_output=True, text=True, env=self.env, timeout=60, **kw)

    def stop(self) -> None:
        for _, proc, _ in reversed(self.procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        self.procs.clear()


def _install() -> None:
    """The SLURM packages, as the build installs its own (sysdeps.sh, apt-get as root)."""
    res = subprocess.run([str(SYSDEPS), "slurm"], capture_output=True, text=True, timeout=1800)
    if res.returncode != 0:
        pytest.fail(f"{SYSDEPS} slurm could not provide SLURM (exit status {res.returncode}):\n"
                    f"{res.stdout[-2000:]}\n{res.stderr[-2000:]}", pytrace=False)


@pytest.fixture(scope="module")
def slurm_cluster(tmp_path_factory):
    """A running single-node SLURM with accounting; yields the environment its clients need."""
    _install()
    root = tmp_path_factory.mktemp("slurm")
    root.chmod(0o755)  # munged insists that the socket's directories be reachable by all
    host = socket.gethostname().split(".")[0]
    ports = {k: _free_port() for k in ("ctld", "slurmd", "dbd", "db")}
    c = Cluster(root)
    for d in ("state", "spool", "db", "munge"):
        (root / d).mkdir()
    (root / "munge").chmod(0o755)
    munge_sock = root / "munge" / "munge.socket"

    # munge: a key of our own, a daemon on our own socket
    res = c.run(["mungekey", "--create", f"--keyfile={root / 'munge' / 'munge.key'}"])
    if res.returncode != 0:
        pytest.fail(f"mungekey could not create a key: {res.stderr.strip()}", pytrace=False)
    c.start("munged", ["munged", "--foreground", "--force", f"--socket={munge_sock}",
                       f"--key-file={root / 'munge' / 'munge.key'}", f"--pid-file={root / 'munge' / 'munged.pid'}",
                       f"--log-file={root / 'munge' / 'munged.log'}", f"--seed-file={root / 'munge' / 'seed'}"],
            root / "munge" / "munged.log")
    c.wait_for("socket", "munged", munge_sock.exists, 20)

    # MariaDB for slurmdbd (sacct reads the accounting through it)
    res = c.run(["mariadb-install-db", "--no-defaults", f"--datadir={root / 'db' / 'data'}", "--user=root",
                 "--auth-root-authentication-method=normal", "--skip-test-db"])
    if res.returncode != 0:
        pytest.fail(f"mariadb-install-db failed: {res.stdout[-1500:]}{res.stderr[-1500:]}", pytrace=False)
    db_sock = root / "db" / "mysql.sock"
    c.start("mariadbd", ["mariadbd", "--no-defaults", f"--datadir={root / 'db' / 'data'}", f"--socket={db_sock}",
                         "--bind-address=127.0.0.1", f"--port={ports['db']}", "--user=root",
                         f"--log-error={root / 'db' / 'error.log'}", "--innodb-use-native-aio=0"],
            root / "db" / "error.log")
    c.wait_for("socket", "mariadbd", db_sock.exists, 60)
    res = c.run(["mariadb", "--no-defaults", f"--socket={db_sock}", "-u", "root", "-e",
                 "CREATE USER 'slurm'@'127.0.0.1' IDENTIFIED BY 'sedtrans-test'; "
                 "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';"])
    if res.returncode != 0:
        c.fail(f"could not create the accounting database user: {res.stderr.strip()}", "mariadbd")

    conf = f"""# single-node SLURM for the sedtrans tests, everything under {root}
ClusterName=sedtrans
SlurmctldHost={host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort={ports['ctld']}
SlurmdPort={ports['slurmd']}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={munge_sock}
StateSaveLocation={root / 'state'}
SlurmdSpoolDir={root / 'spool'}
SlurmctldPidFile={root / 'slurmctld.pid'}
SlurmdPidFile={root / 'slurmd.pid'}
SlurmctldLogFile={root / 'slurmctld.log'}
SlurmdLogFile={root / 'slurmd.log'}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=127.0.0.1
AccountingStoragePort={ports['dbd']}
AccountingStoragePass={munge_sock}
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
MailProg=/bin/true
KillWait=5
MinJobAge=300
NodeName={host} NodeAddr=127.0.0.1 CPUs={os.cpu_count() or 1} State=UNKNOWN
PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""
    (root / "slurm.conf").write_text(conf)
    dbd = root / "slurmdbd.conf"  # slurmdbd reads it from beside slurm.conf
    dbd.write_text(f"""AuthType=auth/munge
AuthInfo=socket={munge_sock}
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort={ports['dbd']}
SlurmUser=root
LogFile={root / 'slurmdbd.log'}
PidFile={root / 'slurmdbd.pid'}
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort={ports['db']}
StorageUser=slurm
StoragePass=sedtrans-test
StorageLoc=slurm_acct_db
""")
    dbd.chmod(0o600)
    c.start("slurmdbd", ["slurmdbd", "-D"], root / "slurmdbd.log")

    def cluster_registered():
        c.run(["sacctmgr", "--immediate", "add", "cluster", "sedtrans"])
        return "sedtrans" in c.run(["sacctmgr", "--noheader", "--parsable2", "list", "cluster", "format=cluster"]).stdout
    c.wait_for("cluster registered by sacctmgr", "slurmdbd", cluster_registered, 30)
    c.start("slurmctld", ["slurmctld", "-D", "-f", str(root / "slurm.conf")], root / "slurmctld.log")
    c.start("slurmd", ["slurmd", "-D", "-N", host, "-f", str(root / "slurm.conf")], root / "slurmd.log")
    c.wait_for("idle node in sinfo", "slurmd",
               lambda: "idle" in c.run(["sinfo", "--noheader", "--format=%T"]).stdout, 60)
    yield c
    c.stop()


@pytest.fixture
def slurm_env(slurm_cluster, monkeypatch):
    monkeypatch.setenv("SLURM_CONF", slurm_cluster.env["SLURM_CONF"])
    return slurm_cluster


@pytest.fixture
def failing_engine(tmp_path, monkeypatch):
    """An engine that fails in the shields = 0.3 scene while the flag file exists (as in test_sweep)."""
    flag = tmp_path / "fail.flag"
    flag.touch()
    wrapper = tmp_path / "liggghts-wrapper"
    wrapper.write_text(f"""#!/bin/sh
case "$PWD" in
  *shields0.3_*) if [ -e {flag} ]; then echo "ERROR: injected failure for the test"; exit 1; fi ;;
esac
exec {engine.liggghts_path()} "$@"
""")
    wrapper.chmod(0o755)
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(wrapper))  # sbatch passes the environment to the jobs
    return flag


def _status(out: Path) -> list[str]:
    with h5py.File(out / "sweep.h5", "r") as f:
        return [s.decode() if isinstance(s, bytes) else s for s in f["status"][()]]


def test_slurm_sweep_survives_a_failing_scene_and_resubmits_only_it(tmp_path, slurm_env, failing_engine):
    spec = load_spec(grid={"shields": [0.2, 0.3, 0.4]}, fixed=FIXED, control=CONTROL)
    out = tmp_path / "sweep"
    cache = tmp_path / "cache"
    counts = slurm.run_sweep_slurm(spec, out, cache=cache, poll=POLL, progress=False)
    assert counts == {"done": 2, "failed": 1, "skipped": 0, "submitted": 3, "unfinished": 0}
    scenes = expand(spec)
    jobs = [json.loads((scene_dir(out, s) / "slurm.json").read_text())["job_id"] for s in scenes]
    # one job per scene, with the scene's ranks and its estimated time limit
    for s, job in zip(scenes, jobs):
        script = (scene_dir(out, s) / "job.sh").read_text()
        assert "#SBATCH --ntasks=1\n" in script
        assert f"#SBATCH --time={slurm.time_limit(s, spec.control)}\n" in script
    # the scheduler's own accounting (sacct) saw the failing job fail and the others complete
    states = [slurm.final_state(j)[0] for j in jobs]
    assert states == ["COMPLETED", "FAILED", "COMPLETED"]
    failed = json.loads((scene_dir(out, scenes[1]) / "failed.json").read_text())
    assert "injected failure" in failed["error"] and "injected failure" in failed["log_tail"]
    assert failed["slurm"]["job_id"] == jobs[1] and failed["slurm"]["state"] == "FAILED"
    status = _status(out)
    assert status[1] == "failed" and {status[0], status[2]} <= COMPLETED
    with h5py.File(out / "sweep.h5", "r") as f:
        assert f["q_sat"][0] > 0 and f["q_sat"][2] > f["q_sat"][0]   # more flux at higher Shields
        assert [j.decode() if isinstance(j, bytes) else j for j in f["slurm_job"][()]] == jobs
    with open(out / "sweep.csv") as fh:
        assert [r["status"] for r in csv.DictReader(fh)] == status

    finished = {i: (scene_dir(out, scenes[i]) / "result.h5").stat().st_mtime_ns for i in (0, 2)}
    failing_engine.unlink()
    counts = slurm.run_sweep_slurm(spec, out, cache=cache, poll=POLL, progress=False)
    assert counts == {"done": 1, "failed": 0, "skipped": 2, "submitted": 1, "unfinished": 0}
    for i, mtime in finished.items():
        assert (scene_dir(out, scenes[i]) / "result.h5").stat().st_mtime_ns == mtime
    assert not (scene_dir(out, scenes[1]) / "failed.json").exists()
    assert set(_status(out)) <= COMPLETED


def test_a_job_killed_by_the_scheduler_is_recorded_then_resubmitted_and_resumed(tmp_path, slurm_env):
    """scancel while the job runs: the follower records the kill; the next call resubmits
    and the run goes on from its completed segments."""
    control = {**CONTROL, "max_time": 40.0, "average_time": 30.0}
    spec = load_spec(grid={"shields": [0.3]}, fixed=FIXED, control=control)
    out = tmp_path / "sweep"
    d = scene_dir(out, expand(spec)[0])
    got = {}
    follower = threading.Thread(target=lambda: got.update(slurm.run_sweep_slurm(
        spec, out, cache=tmp_path / "cache", poll=POLL, progress=False)))
    follower.start()
    deadline = time.monotonic() + 120
    state = d / "state.json"
    while time.monotonic() < deadline and not (state.exists() and json.loads(state.read_text())["segments"]):
        time.sleep(0.1)
    assert state.exists(), "the job never completed a segment"
    job = json.loads((d / "slurm.json").read_text())["job_id"]
    subprocess.run(["scancel", job], check=True, env=slurm_env.env)
    follower.join(timeout=120)
    assert got == {"done": 0, "failed": 1, "skipped": 0, "submitted": 1, "unfinished": 0}
    failed = json.loads((d / "failed.json").read_text())
    assert failed["slurm"]["state"] == "CANCELLED" and f"SLURM job {job} was cancelled" in failed["error"]
    assert _status(out) == ["failed"]
    kept = json.loads(state.read_text())["segments"]
    assert kept and not (d / "result.h5").exists()

    counts = slurm.run_sweep_slurm(spec, out, cache=tmp_path / "cache", poll=POLL, progress=False)
    assert counts == {"done": 1, "failed": 0, "skipped": 0, "submitted": 1, "unfinished": 0}
    assert json.loads(state.read_text())["segments"][:len(kept)] == kept   # resumed, not restarted
    assert set(_status(out)) <= COMPLETED


def test_time_limit_grows_with_the_scene_and_has_a_floor():
    small = Scene.from_dict({"density_ratio": 2.0, "shields": 0.3, **FIXED})
    paper = Scene(density_ratio=2.0, shields=0.3)
    quick, full = RunControl(**CONTROL), RunControl()
    assert slurm.time_limit(small, quick) == slurm.MIN_MINUTES
    # the paper's box (~11,000 grains, 1000 sqrt(d/g) at t_c/15): most of an hour, from the
    # cost model by hand
    steps = (full.max_time + 8 * full.settle_time) / paper.resolved.timestep
    segments = math.ceil(full.max_time / full.segment_time) + 8
    by_hand = (slurm.SAFETY * steps * (slurm.STEP_SECONDS + slurm.GRAIN_STEP_SECONDS * paper.n_grains)
               + slurm.JOB_START_SECONDS + segments * slurm.SEGMENT_START_SECONDS) / 60
    assert slurm.time_limit(paper, full) == pytest.approx(by_hand, rel=0.05)
    assert 30 < slurm.time_limit(paper, full) < 24 * 60
    two = RunControl(nprocs=2)
    assert slurm.time_limit(paper, two) < slurm.time_limit(paper, full)


def test_missing_slurm_commands_are_named(monkeypatch):
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(slurm.SlurmError, match="sbatch not found: --scheduler slurm needs the SLURM client"):
        slurm._cmd(["sbatch", "--version"])


def test_job_script_asks_for_the_scene_resources(tmp_path):
    scene = Scene(density_ratio=2.0, shields=0.3)
    text = slurm.job_script(tmp_path, scene, RunControl(nprocs=4), 95, partition="short",
                            sbatch_args=["--account=abc"], python="/opt/py")
    lines = text.splitlines()
    assert lines[0] == "#!/bin/bash"
    for want in ("#SBATCH --ntasks=4", "#SBATCH --time=95", "#SBATCH --partition=short", "#SBATCH --account=abc",
                 f"#SBATCH --chdir={tmp_path}", f"#SBATCH --output={tmp_path}/slurm-%j.out"):
        assert want in lines
    assert lines[-1] == f"exec /opt/py -m sedtrans.slurm job {tmp_path}"
