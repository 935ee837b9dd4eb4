"""Sweeps on a SLURM cluster: one batch job per scene, followed to the end, resumable.

``run_sweep_slurm`` is :func:`sedtrans.sweep.run_sweep` with the scenes dispatched
to SLURM instead of a local thread pool, into the same layout
(``OUT/scenes/<label>-<key>/``, ``sweep.json``, ``sweep.h5``, ``sweep.csv``):

- a scene with a ``result.h5`` is skipped;
- a scene whose job (``slurm.json``: its job id) is still queued or running is
  followed, not submitted again;
- every other scene (never submitted, failed, killed, timed out) is submitted
  with ``sbatch``: ``--ntasks`` the scene's MPI ranks, ``--time`` estimated from
  the scene by :func:`time_limit` (or given).  The job runs
  ``python -m sedtrans.slurm job SCENE_DIR``, which is the local sweep's
  :func:`sedtrans.sweep.run_one` on that scene: a failure is recorded in
  ``failed.json`` with the tail of its log.  Runs go in resumable segments, so a
  job that hits its time limit loses at most the segment under way and the next
  submission goes on from there.

The jobs are followed with ``squeue`` until none is queued or running; the final
state of each comes from ``sacct`` (or, without SLURM accounting, ``scontrol
show job``).  A job that ended without a result and without a failure record
(killed at its time limit, cancelled, node failure) gets a ``failed.json`` naming
its SLURM state and the tail of its output, so the table shows it and the next
invocation resubmits it.  The table is rewritten whenever a job ends.
"""
from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import shlex
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from . import sweep
from .bed import prepare_bed
from .physical import PhysicalScene
from .scene import RunControl, Scene

__all__ = ["SlurmError", "ACTIVE_STATES", "time_limit", "job_script", "submit", "queue_states", "final_state",
           "run_sweep_slurm", "run_job", "main", "STEP_SECONDS", "GRAIN_STEP_SECONDS", "SAFETY", "MIN_MINUTES",
           "POLL_SECONDS"]

#: Job states in which a job may still produce its result (squeue's %T long names).
ACTIVE_STATES = frozenset({"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "REQUEUED", "REQUEUE_HOLD",
                           "REQUEUE_FED", "RESIZING", "SUSPENDED", "SIGNALING", "STAGE_OUT", "STOPPED",
                           "RESV_DEL_HOLD"})

#: Engine cost model for :func:`time_limit`, from LIGGGHTS's own 'Loop time' on the 2-core
#: build machine, transport with the fluid: 0.20 s for 6400 steps of 86 grains and 5.7 s for
#: 32000 steps of 1109 grains, i.e. (1.9e-5 + 1.44e-7 x grains / ranks) s per step.
STEP_SECONDS = 1.9e-5
GRAIN_STEP_SECONDS = 1.44e-7
#: Margin of the estimate: slower cluster cores, a loaded node, the Python driver.
SAFETY = 3.0
#: Start of each job (Python, imports, the bed cache) and of each LIGGGHTS segment, in s.
JOB_START_SECONDS, SEGMENT_START_SECONDS = 60.0, 5.0
#: The shortest time limit asked for, in minutes (schedulers round small limits up anyway).
MIN_MINUTES = 5
#: How often a followed sweep asks squeue, in s: often enough for a human, rarely enough for
#: the controller (clusters ask users to keep polling to a minute or so).
POLL_SECONDS = 30.0


class SlurmError(RuntimeError):
    """A SLURM command is missing or failed; the message quotes it and its error output."""


def _cmd(args: list[str], *, check: bool = True, timeout: float = 120.0) -> subprocess.CompletedProcess:
    try:
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError:
        raise SlurmError(f"{args[0]} not found: --scheduler slurm needs the SLURM client commands (sbatch, squeue, "
                         "sacct, scontrol; Debian package slurm-client) on the PATH") from None
    except subprocess.TimeoutExpired:
        raise SlurmError(f"{shlex.join(args)} did not answer within {timeout:.0f} s") from None
    if check and proc.returncode != 0:
        raise SlurmError(f"{shlex.join(args)} failed (status {proc.returncode}): {proc.stderr.strip()}")
    return proc


def time_limit(scene: Scene, control: RunControl) -> int:
    """A time limit in minutes for one scene's job: the cost of a worst-case bed
    preparation plus a run to ``max_time``, from :data:`STEP_SECONDS` and
    :data:`GRAIN_STEP_SECONDS`, times :data:`SAFETY`.  Too short costs only a
    resubmission (the run resumes from its last segment); too long only queue priority."""
    chunks = inspect.signature(prepare_bed).parameters["max_chunks"].default
    simulated = control.max_time + chunks * control.settle_time  # sqrt(d/g)
    steps = simulated / scene.resolved.timestep
    per_step = STEP_SECONDS + GRAIN_STEP_SECONDS * scene.n_grains / int(control.nprocs)
    segments = math.ceil(control.max_time / control.segment_time) + chunks
    seconds = SAFETY * steps * per_step + JOB_START_SECONDS + segments * SEGMENT_START_SECONDS
    return max(MIN_MINUTES, math.ceil(seconds / 60.0))


def job_script(d: Path, scene: Scene, control: RunControl, minutes: int, *, partition: str | None = None,
               sbatch_args=(), python: str | None = None) -> str:
    """The batch script of one scene: its resources as ``#SBATCH`` lines, then the job."""
    lines = ["#!/bin/bash",
             f"#SBATCH --job-name=sedtrans-{scene.label}",
             f"#SBATCH --ntasks={int(control.nprocs)}",
             "#SBATCH --cpus-per-task=1",
             f"#SBATCH --time={minutes}",
             f"#SBATCH --chdir={d}",
             f"#SBATCH --output={d}/slurm-%j.out"]
    if partition:
        lines.append(f"#SBATCH --partition={partition}")
    lines += [f"#SBATCH {a}" for a in sbatch_args]
    lines += ["# one scene of a sedtrans sweep: resumable, see python -m sedtrans.slurm job --help",
              f"exec {shlex.quote(python or sys.executable)} -m sedtrans.slurm job {shlex.quote(str(d))}", ""]
    return "\n".join(lines)


def _atomic_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def submit(d: Path, scene: Scene, control: RunControl, *, phys: PhysicalScene | None = None,
           cache: Path | None = None, minutes: int | None = None, partition: str | None = None,
           sbatch_args=()) -> str:
    """Submit the job of one scene (``d/job.json``, ``d/job.sh``); record and return its job id."""
    d = Path(d).resolve()
    d.mkdir(parents=True, exist_ok=True)
    minutes = minutes or time_limit(scene, control)
    _atomic_json(d / "job.json", {"scene": scene.to_dict(), "control": control.to_dict(),
                                  "physical": asdict(phys) if phys is not None else None,
                                  "cache": str(Path(cache).resolve()) if cache else None})
    (d / "job.sh").write_text(job_script(d, scene, control, minutes, partition=partition, sbatch_args=sbatch_args))
    (d / "failed.json").unlink(missing_ok=True)
    out = _cmd(["sbatch", "--parsable", str(d / "job.sh")]).stdout.strip()
    job_id = out.split(";")[0]  # --parsable prints "id" or "id;cluster"
    if not job_id.isdigit():
        raise SlurmError(f"sbatch printed {out!r}, not a job id")
    _atomic_json(d / "slurm.json", {"job_id": job_id, "time_limit_minutes": minutes,
                                    "submitted": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    return job_id


def queue_states(job_ids) -> dict:
    """Job id -> state of the jobs squeue still lists (queued, running, completing)."""
    ids = sorted(set(job_ids))
    if not ids:
        return {}
    proc = _cmd(["squeue", "--noheader", "--format=%i|%T", "--jobs=" + ",".join(ids)], check=False)
    if proc.returncode != 0:
        if "Invalid job id" in proc.stderr:  # none of them is known any more
            return {}
        raise SlurmError(f"squeue failed (status {proc.returncode}): {proc.stderr.strip()}")
    states = {}
    for line in proc.stdout.splitlines():
        if "|" in line:
            jid, state = line.strip().split("|", 1)
            states[jid] = state
    return states


def final_state(job_id: str) -> tuple[str, str]:
    """(state, exit code) of a job that left the queue: from sacct (SLURM accounting),
    else from the controller (``scontrol show job``, kept for MinJobAge), else UNKNOWN."""
    proc = _cmd(["sacct", "--noheader", "--parsable2", "--allocations", "--jobs=" + job_id,
                 "--format=JobID,State,ExitCode"], check=False)
    if proc.returncode == 0:
        for line in proc.stdout.splitlines():
            parts = line.strip().split("|")
            if len(parts) == 3 and parts[0] == job_id:
                state = parts[1].split()[0]  # "CANCELLED by 0" -> CANCELLED
                if state not in ACTIVE_STATES:  # accounting may lag the controller by a moment
                    return state, parts[2]
    proc = _cmd(["scontrol", "show", "job", "--oneliner", job_id], check=False)
    if proc.returncode == 0:
        fields = dict(kv.split("=", 1) for kv in proc.stdout.split() if "=" in kv)
        if "JobState" in fields:
            return fields["JobState"], fields.get("ExitCode", "")
    return "UNKNOWN", ""


def _tail(path: Path, lines: int = 25) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _settle(d: Path, scene: Scene, job_id: str, state: str, exit_code: str) -> bool:
    """After job ``job_id`` of the scene in ``d`` ended: True when it left a result;
    otherwise make sure a failure is recorded, with the job's SLURM state."""
    if (d / "result.h5").exists():
        return True
    output = d / f"slurm-{job_id}.out"
    failed = d / "failed.json"
    if failed.exists():  # the scene itself failed: the job recorded why
        rec = json.loads(failed.read_text())
    else:
        why = {"TIMEOUT": "hit its time limit", "CANCELLED": "was cancelled", "NODE_FAIL": "lost its node",
               "OUT_OF_MEMORY": "ran out of memory", "PREEMPTED": "was preempted"}.get(state, f"ended {state}")
        rec = {"scene": scene.to_dict(), "type": "SlurmJobEnded", "log_tail": _tail(output),
               "error": f"SLURM job {job_id} {why} (state {state}, exit code {exit_code or '?'}) without a "
                        "result; the next `sedtrans sweep --scheduler slurm` resubmits it and the run resumes "
                        "from its last completed segment"}
    rec["slurm"] = {"job_id": job_id, "state": state, "exit_code": exit_code, "output": output.name}
    _atomic_json(failed, rec)
    return False


def run_sweep_slurm(spec: sweep.SweepSpec, out: Path, *, cache: Path | None = None, minutes: int | None = None,
                    partition: str | None = None, sbatch_args=(), wait: bool = True, poll: float = POLL_SECONDS,
                    progress: bool | None = None) -> dict:
    """Submit, follow and collect the scenes of ``spec`` as SLURM jobs (see the module docstring).

    Parameters
    ----------
    cache : Path, optional
        Bed cache of the jobs (default: theirs, :func:`sedtrans.bed.cache_dir`); it must be
        on a file system the compute nodes share.
    minutes : int, optional
        Time limit of every job; default :func:`time_limit` of each scene.
    partition : str, optional
        ``sbatch --partition``.
    sbatch_args : sequence of str
        More ``sbatch`` options, e.g. ``--account=ABC``.
    wait : bool
        Follow the jobs until they end (default); otherwise return after submitting.
    poll : float
        Seconds between two squeue calls while following.

    Returns
    -------
    dict
        ``done``, ``failed``, ``skipped`` (finished before), ``submitted`` (this call)
        and ``unfinished`` (still queued or running when the call returned).
    """
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if progress is None:
        progress = sys.stderr.isatty()
    if not (poll > 0 and math.isfinite(poll)):
        raise ValueError(f"poll = {poll!r} must be a number of seconds > 0")
    pairs = sweep.expand_physical(spec)
    scenes = [s for s, _ in pairs]
    sweep.write_spec(out, spec)
    sweep.report_older_runs(out, [sweep.Entry(i, s, p) for i, (s, p) in enumerate(pairs)])
    counts = {"done": 0, "failed": 0, "skipped": 0, "submitted": 0, "unfinished": 0}
    recorded = {}
    for i, s in enumerate(scenes):
        d = sweep.scene_dir(out, s)
        if (d / "slurm.json").exists():
            recorded[i] = json.loads((d / "slurm.json").read_text())["job_id"]
    in_queue = queue_states(recorded.values())
    follow = {}
    for i, (scene, phys) in enumerate(pairs):
        d = sweep.scene_dir(out, scene)
        if (d / "result.h5").exists():
            counts["skipped"] += 1
        elif i in recorded and recorded[i] in in_queue:
            follow[i] = recorded[i]
        else:
            follow[i] = submit(d, scene, spec.control, phys=phys, cache=cache, minutes=minutes,
                               partition=partition, sbatch_args=sbatch_args)
            counts["submitted"] += 1
    sweep.collect(out, scenes)
    last = None
    while follow and wait:
        states = queue_states(follow.values())
        for i, job_id in list(follow.items()):
            if job_id in states:
                continue
            state, code = final_state(job_id)
            ok = _settle(sweep.scene_dir(out, scenes[i]), scenes[i], job_id, state, code)
            counts["done" if ok else "failed"] += 1
            del follow[i]
            sweep.collect(out, scenes)
        summary = ", ".join(f"{n} {st}" for st, n in sorted(_tally(states.values()).items()))
        line = f"sweep (slurm): {len(follow)} jobs {summary or 'left'}; done {counts['done']}, failed {counts['failed']}"
        if progress and line != last:
            print(line, file=sys.stderr, flush=True)
            last = line
        if follow:
            time.sleep(poll)
    counts["unfinished"] = len(follow)
    sweep.collect(out, scenes)
    return counts


def _tally(states) -> dict:
    out = {}
    for s in states:
        out[s] = out.get(s, 0) + 1
    return out


def run_job(d: Path) -> int:
    """The body of one job: run the scene of ``d/job.json`` (resuming), exit status 0 or 1."""
    d = Path(d)
    job = json.loads((d / "job.json").read_text())
    scene = Scene.from_dict(job["scene"])
    control = replace(RunControl(), **job["control"])
    phys = PhysicalScene(**job["physical"]) if job.get("physical") else None
    cache = Path(job["cache"]) if job.get("cache") else None
    ok = sweep.run_one(scene, control, d, cache=cache, phys=phys)
    if not ok:
        print(f"sedtrans: scene {scene.label} failed: see {d / 'failed.json'}", file=sys.stderr)
    return 0 if ok else 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sedtrans.slurm",
                                description="The inside of a sedtrans SLURM job (written by sedtrans sweep "
                                            "--scheduler slurm).")
    sub = p.add_subparsers(dest="what", required=True)
    j = sub.add_parser("job", help="run the scene of SCENE_DIR/job.json, resuming from its last segment")
    j.add_argument("scene_dir")
    args = p.parse_args(argv)
    return run_job(Path(args.scene_dir))


if __name__ == "__main__":
    sys.exit(main())
