"""Running the patched LIGGGHTS engine (``build/liggghts``), serially or under MPI.

This is the only module that starts LIGGGHTS processes.  A run streams the
engine's output line by line to an optional callback (for progress), keeps the
whole output in a log file, and turns a LIGGGHTS ``ERROR:`` into a
:class:`LiggghtsError` that quotes it together with the tail of the log.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

from .paths import liggghts_binary, repo_root

__all__ = ["LiggghtsError", "RunResult", "repo_root", "liggghts_path", "mpi_command", "run_deck"]


class LiggghtsError(RuntimeError):
    """LIGGGHTS stopped with an error (or was killed); ``log_tail`` holds its last lines."""

    def __init__(self, message: str, log_tail: str = "", returncode: int | None = None):
        super().__init__(message)
        self.log_tail = log_tail
        self.returncode = returncode

    def __str__(self) -> str:
        base = super().__str__()
        return f"{base}\n--- last lines of the log ---\n{self.log_tail}" if self.log_tail else base


@dataclass
class RunResult:
    returncode: int
    log: Path
    seconds: float


def liggghts_path(path: Path | str | None = None) -> Path:
    """The engine ``path``, by default :func:`sedtrans.paths.liggghts_binary`, checked to exist."""
    path = liggghts_binary() if path is None else Path(path)
    if not path.exists():
        raise LiggghtsError(f"LIGGGHTS engine not found at {path}: run `make` at the repository root")
    return path


def mpi_command(nprocs: int) -> list[str]:
    """Prefix that starts ``nprocs`` ranks (empty for a serial run).

    Open MPI refuses to start as root unless told, and refuses more ranks than
    cores unless oversubscription is allowed; both are set here so that a run
    behaves the same in a container, on a laptop and on CI.
    """
    if nprocs < 1:
        raise ValueError(f"number of MPI ranks must be >= 1, got {nprocs}")
    if nprocs == 1:
        return []
    mpirun = shutil.which("mpirun")
    if not mpirun:
        raise LiggghtsError("mpirun not found: install Open MPI (make does this on Debian)")
    cmd = [mpirun, "-np", str(nprocs), "--oversubscribe"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


def _tail(path: Path, lines: int = 25) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(text[-lines:])


def run_deck(deck: Path | str, cwd: Path | str, *, nprocs: int = 1, log_name: str = "log.liggghts",
             variables: Mapping[str, object] | None = None, on_line: Callable[[str], None] | None = None,
             timeout: float | None = None, extra_args: Sequence[str] = (),
             liggghts: Path | str | None = None) -> RunResult:
    """Run one LIGGGHTS input deck.

    Parameters
    ----------
    deck : path
        The input script (relative paths are taken from ``cwd``).
    cwd : path
        Working directory of the run; outputs the deck writes land here.
    nprocs : int
        MPI ranks (1 = serial, no mpirun).
    log_name : str
        LIGGGHTS's own log file (``-log``), kept in ``cwd``.
    variables : mapping, optional
        Passed as ``-var NAME VALUE``; they take precedence over the deck's own
        index-style definitions.
    on_line : callable, optional
        Called with every line the engine prints (progress display).
    timeout : float, optional
        Seconds before the run is killed (raises :class:`LiggghtsError`).
    extra_args : sequence of str
        Further command-line arguments of the engine.
    liggghts : path, optional
        The engine to run (default :func:`sedtrans.paths.liggghts_binary`), e.g. to time
        two builds against each other in one process.

    Raises
    ------
    LiggghtsError
        When LIGGGHTS exits non-zero, prints ``ERROR``, or is killed.
    """
    import time

    cwd = Path(cwd)
    log = cwd / log_name
    exe = liggghts_path(liggghts)
    cmd = [*mpi_command(nprocs), str(exe), "-in", str(deck), "-log", log_name]
    for name, value in (variables or {}).items():
        cmd += ["-var", str(name), str(value)]
    cmd += list(extra_args)
    start = time.monotonic()
    errors: list[str] = []
    recent: deque[str] = deque(maxlen=25)  # what the engine printed, for when no log exists
    # A new session, so that a timeout or Ctrl-C stops mpirun and all its ranks.
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            errors="replace", start_new_session=True)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            line = line.rstrip("\n")
            recent.append(line)
            if line.startswith("ERROR"):
                errors.append(line)
            if on_line is not None:
                on_line(line)
            if timeout is not None and time.monotonic() - start > timeout:
                os.killpg(proc.pid, signal.SIGKILL)
                raise LiggghtsError(f"LIGGGHTS run {deck} killed after the {timeout:.0f} s timeout",
                                    _tail(log) or "\n".join(recent))
        rc = proc.wait()
    except BaseException:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise
    seconds = time.monotonic() - start
    if rc != 0 or errors:
        first = errors[0] if errors else f"LIGGGHTS ({exe}) exited with status {rc}"
        # LIGGGHTS repeats the message with stray bytes on a second line: quote the first.
        raise LiggghtsError(f"LIGGGHTS run {deck} in {cwd} failed: {first}", _tail(log) or "\n".join(recent), rc)
    return RunResult(rc, log, seconds)
