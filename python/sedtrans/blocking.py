"""The error of a time average: blocking until the estimate plateaus.

A run's summary value is the mean of a correlated time series over a window
(q_sat of Eq. 29 over [t_steady, t_end], ...).  Its standard error is read by
blocking (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)): the samples are
averaged over blocks of 1, 2, 4, ... samples, and the standard error of the mean
of the block means, s_b/√n_b, rises with the block length b until the blocks are
longer than the correlation time, then stays level.  :func:`window_mean` grows
the blocks until that plateau is reached and says whether it was:

- a level is a *plateau* when its blocks are at least :data:`BLOCKS_PER_CORRELATION`
  times the correlation time its own estimate implies, and none of the
  :data:`PLATEAU_LEVELS` or more longer levels (each with at least
  :data:`MIN_BLOCKS` blocks) rises above it by more than :data:`RISE_SIGMA` of
  its own uncertainty;
- the error is read at the top of that tested plateau, blocks 2^PLATEAU_LEVELS
  times longer than the plateau level's: at least 40 correlation times, where the
  estimate is short of the asymptote by at most ~2.5% of the variance, and its own
  noise (few blocks) is carried by Student's t in :meth:`WindowMean.interval`;
- without a plateau the error is the largest estimate of any level with
  :data:`MIN_BLOCKS` blocks: a lower bound, flagged (``plateau`` False, with the
  reason), and the run's error target is not met by it.

The integrated correlation time τ_int it reports is defined by
err² = σ² · 2 τ_int / T (σ² the variance of the samples, T the window): for
independent samples τ_int is half the sampling interval.  A fluctuation much
slower than the window is invisible to this (or any) estimate from one window:
the coverage check of :mod:`sedtrans.reproduce` (``coverage``) compares windows
of long runs with their converged value.

Pure functions: arrays in, numbers out.  Times in the units of ``t`` (√(d/g)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["MIN_BLOCKS", "PLATEAU_LEVELS", "BLOCKS_PER_CORRELATION", "RISE_SIGMA", "BlockingLevel", "FIXED_BLOCK", "FIXED_MIN_BLOCKS",
           "WindowMean", "blocking_levels", "window_mean", "window", "fixed_block_error"]

#: A level's error is read from at least this many blocks: with n blocks it is itself
#: uncertain by 1/√(2(n − 1)), 27% for 8.
MIN_BLOCKS = 8
#: The plateau is tested over at least this many further doublings of the block length
#: (blocks 4 times longer): a rise slower than that cannot be told from noise anyway.
PLATEAU_LEVELS = 2
#: A plateau's blocks are at least this many correlation times long: for an exponentially
#: decaying correlation the estimate of blocks of length b is short of the asymptote by a
#: fraction τ/b of the variance: 10% at the plateau level, 2.5% at the level the error
#: is read from (4 times longer).  On AR(1) series its 95% intervals then cover the true
#: mean in 95% of windows (tests/test_blocking.py).
BLOCKS_PER_CORRELATION = 10.0
#: A longer level "rises" when it exceeds the plateau's estimate by more than this many
#: of its own standard uncertainties.
RISE_SIGMA = 2.0


@dataclass(frozen=True)
class BlockingLevel:
    """One blocking level: blocks of ``block`` (time) ``samples`` samples long, ``blocks`` of them,
    the standard error ``error`` of the mean they give and its uncertainty."""

    block: float
    samples: int
    blocks: int
    error: float

    @property
    def uncertainty(self) -> float:
        """Standard uncertainty of ``error``: error/√(2(n − 1)) for n independent blocks."""
        return self.error / math.sqrt(2.0 * (self.blocks - 1)) if self.blocks > 1 else math.nan


@dataclass(frozen=True)
class WindowMean:
    """A window mean and its error (:func:`window_mean`).

    Attributes
    ----------
    mean : float
        Mean of the samples in the window.
    error : float
        Its standard error (a lower bound when ``plateau`` is False); NaN with fewer
        than :data:`MIN_BLOCKS` samples.
    error_uncertainty : float
        Standard uncertainty of ``error`` (error/√(2(n − 1)), n = ``blocks``).
    correlation_time : float
        Integrated correlation time τ_int, err² = σ² 2 τ_int / T (time units).
    block, blocks : float, int
        Block length (time) and number of the blocks the error is read from.
    plateau : bool
        Whether the blocking estimate reached a plateau (see the module).
    duration : float
        Length T of the window (samples × sampling interval).
    samples : int
    reason : str
        Empty with a plateau; otherwise why there is none.
    levels : tuple of BlockingLevel
        The whole blocking curve (levels with at least :data:`MIN_BLOCKS` blocks).
    """

    mean: float
    error: float
    error_uncertainty: float
    correlation_time: float
    block: float
    blocks: int
    plateau: bool
    duration: float
    samples: int
    reason: str = ""
    levels: tuple = ()

    def interval(self, confidence: float = 0.95) -> tuple[float, float]:
        """The ``confidence`` interval of the mean: ± Student's t with ``blocks`` − 1 degrees
        of freedom times the error (the error is itself estimated from that many blocks)."""
        if not (0.0 < confidence < 1.0):
            raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")
        if not (np.isfinite(self.error) and self.blocks > 1):
            return math.nan, math.nan
        h = float(stats.t.ppf(0.5 + 0.5 * confidence, self.blocks - 1)) * self.error
        return self.mean - h, self.mean + h

    def covers(self, value: float, confidence: float = 0.95) -> bool:
        lo, hi = self.interval(confidence)
        return bool(lo <= value <= hi)


def blocking_levels(x, dt: float) -> list[BlockingLevel]:
    """The blocking curve of a series sampled every ``dt``: for blocks of 1, 2, 4, ...
    samples (pairwise merging; an odd block at the end of a level is dropped), the
    standard error s/√n of the mean of the n block means, while n ≥ :data:`MIN_BLOCKS`."""
    level = np.asarray(x, float)
    if level.ndim != 1:
        raise ValueError(f"x has shape {level.shape}: a window mean needs a 1D series")
    if not dt > 0:
        raise ValueError(f"dt = {dt!r} must be > 0 (the sampling interval)")
    out, size = [], 1
    while len(level) >= MIN_BLOCKS:
        out.append(BlockingLevel(size * dt, size, len(level), float(level.std(ddof=1) / math.sqrt(len(level)))))
        n = len(level) // 2 * 2
        level = 0.5 * (level[:n:2] + level[1:n:2])
        size *= 2
    return out


def window_mean(x, dt: float) -> WindowMean:
    """Mean of the samples ``x`` (every ``dt``) and its standard error by blocking, grown
    until the estimate plateaus (see the module for the rule).

    Parameters
    ----------
    x : array_like (n,)
        The samples of the window, equally spaced.
    dt : float
        Their spacing (time).

    Returns
    -------
    WindowMean

    Notes
    -----
    Level k: blocks of b_k = 2^k dt, n_k of them, e_k = s_k/√n_k, δ_k = e_k/√(2(n_k − 1)),
    τ_k = T e_k²/(2 σ²).  The plateau is the first k with b_k ≥ K τ_k
    (K = :data:`BLOCKS_PER_CORRELATION`) and e_j ≤ e_k + 2 δ_j for every longer level j,
    of which there are at least :data:`PLATEAU_LEVELS`; the error is e_{k+2}, with
    n_{k+2} − 1 degrees of freedom.  Flyvbjerg & Petersen (1989), Sec. III.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> w = window_mean(rng.standard_normal(10000), 0.1)
    >>> w.plateau, round(w.error * 100, 1), round(w.correlation_time, 2)
    (True, 1.0, 0.05)
    """
    x = np.asarray(x, float)
    n = x.size
    if n == 0:
        return WindowMean(math.nan, math.nan, math.nan, math.nan, math.nan, 0, False, 0.0, 0, "no samples")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x holds {int(np.sum(~np.isfinite(x)))} non-finite sample(s): a window mean needs finite "
                         "samples")
    mean, duration = float(x.mean()), n * dt
    levels = blocking_levels(x, dt)
    if len(levels) < 1:
        return WindowMean(mean, math.nan, math.nan, math.nan, math.nan, n, False, duration, n,
                          f"{n} sample(s): an error needs at least {MIN_BLOCKS}")
    var = float(x.var(ddof=1))

    def tau(level):
        return duration * level.error**2 / (2.0 * var) if var > 0 else 0.0

    def result(i, plateau, reason=""):
        lv = levels[i]
        return WindowMean(mean, lv.error, lv.uncertainty, tau(lv), lv.block, lv.blocks, plateau, duration, n,
                          reason, tuple(levels))

    if var == 0.0:      # a constant series: its mean is exact
        return result(0, True)
    for k in range(len(levels) - PLATEAU_LEVELS):
        lv = levels[k]
        if lv.block < BLOCKS_PER_CORRELATION * tau(lv):
            continue
        if all(h.error <= lv.error + RISE_SIGMA * h.uncertainty for h in levels[k + 1:]):
            return result(k + PLATEAU_LEVELS, True)
    top = int(np.argmax([lv.error for lv in levels]))
    longest = levels[-1]
    return result(top, False,
                  f"no plateau: the blocking estimate has not levelled off within blocks of {longest.block:.3g} "
                  f"({longest.blocks} blocks of a window of {duration:.4g}); the correlation time is at least "
                  f"{tau(levels[top]):.3g}, and a plateau needs blocks of {BLOCKS_PER_CORRELATION:g} correlation "
                  f"times with {MIN_BLOCKS * 2 ** PLATEAU_LEVELS} of them in the window: the error is a lower bound")


def window(t, x, t0: float | None = None, t1: float | None = None) -> WindowMean:
    """:func:`window_mean` of the samples of ``x`` at times ``t`` in [t0, t1) (default: all),
    with the sampling interval the median spacing of ``t``."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"t and x must be 1D arrays of one length, got {t.shape} and {x.shape}")
    m = np.ones(len(t), bool)
    if t0 is not None:
        m &= t >= t0 - 1e-9
    if t1 is not None:
        m &= t < t1 - 1e-9
    tw = t[m]
    dt = float(np.median(np.diff(tw))) if len(tw) > 1 else 1.0
    return window_mean(x[m], dt)


#: The estimator used before :func:`window_mean` (kept for the coverage comparison of
#: :mod:`sedtrans.reproduce`): blocks of this length (√(d/g)) ...
FIXED_BLOCK = 5.0
#: ... merged pairwise while at least this many remain, and the largest estimate taken.
FIXED_MIN_BLOCKS = 8


def fixed_block_error(t, x, t0: float, t1: float, block: float = FIXED_BLOCK,
                      min_blocks: int = FIXED_MIN_BLOCKS) -> tuple[float, float, int]:
    """(mean, standard error, blocks) of ``x`` over [t0, t1) by the estimator used before
    :func:`window_mean`: means over consecutive blocks of ``block``, merged pairwise while
    at least ``min_blocks`` remain, the largest standard error of the levels.  It stops
    at blocks of (window)/min_blocks whatever the correlation time, and says nothing when
    that is too short: on a 200 √(d/g) window it sees correlations up to 25 √(d/g) only.
    NaN with fewer than two blocks."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    m = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
    nb = int(math.floor((t1 - t0) / block + 1e-9))
    index = np.floor((t[m] - t0) / block + 1e-9).astype(int)
    keep = index < nb
    count = np.bincount(index[keep], minlength=nb)
    level = (np.bincount(index[keep], x[m][keep], minlength=nb) / np.maximum(count, 1))[count > 0]
    if len(level) < 2:
        return (float(level.mean()) if len(level) else math.nan), math.nan, len(level)
    mean, blocks, err = float(level.mean()), len(level), 0.0
    while True:
        err = max(err, float(level.std(ddof=1) / math.sqrt(len(level))))
        if len(level) // 2 < min_blocks:
            return mean, err, blocks
        n = len(level) // 2 * 2
        level = 0.5 * (level[:n:2] + level[1:n:2])
