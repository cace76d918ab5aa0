"""What every benchmark shares: the one timer, the case records and the
seeded data (imported by ``benchmarks.cases``, ``benchmarks.capi`` and the
other benchmark modules, which do not import each other).

The timer
---------
``measure(cases, *, number=None, repeat=7, warmup=1, stat="min")`` times
every benchmark of the suite.  ``cases`` maps a name to a zero-argument
callable; the result maps each name to seconds per call.

- ``warmup`` untimed calls of each case come first (caches, lazy imports,
  first-call allocations).
- ``number``, the calls per repeat, is chosen per case when None: enough for
  one repeat to last 20 to 50 ms (the clock's resolution and one call's
  overhead then vanish), and a single call for a case slower than that.
- The cases take turns: repeat ``r`` of every case runs before repeat
  ``r + 1`` of any, so that a shared machine's drift in speed (over seconds)
  reaches every case alike and the ratios between them hold.
- Each repeat is timed with ``timeit`` (``time.perf_counter``, the garbage
  collector off during the repeat, the call made through one loop), and the
  statistic over the ``repeat`` repeats is their minimum (``stat="min"``:
  the least disturbed run; noise only ever adds time) or their median
  (``stat="median"``).
"""

from __future__ import annotations

import statistics
import time
import timeit
from dataclasses import dataclass, field

import numpy as np

from ninpos import WCS, Coordsys

SEED = 20240611

#: A repeat lasts at least this long when ``number`` is chosen automatically...
MIN_REPEAT_S = 0.020
#: ... and is aimed at this (at most 50 ms for a case whose cost is steady).
TARGET_REPEAT_S = 0.030
STATS = {"min": min, "median": statistics.median}


def _clock():
    """The clock of every repeat (a module function, so tests can replace it)."""
    return time.perf_counter()


def _calibrate(timer):
    """Calls per repeat so that one repeat lasts 20-50 ms (1 for a slow case)."""
    n = 1
    while True:
        t = timer.timeit(n)
        if t >= MIN_REPEAT_S:
            return n
        # Aim at the middle of the window; grow at most 100x a step, since a
        # first call timed at the clock's resolution says little.
        n = max(n + 1, min(n * 100, int(n * TARGET_REPEAT_S / max(t, 1e-9))))


def measure(cases, *, number=None, repeat=7, warmup=1, stat="min"):
    """Time each case, the cases taking turns; seconds per call.

    Parameters
    ----------
    cases : mapping of str to callable
        Name -> zero-argument callable (what is timed; its result is dropped).
    number : int, optional
        Calls per repeat, the same for every case.  None (the default)
        chooses it per case so that a repeat lasts 20-50 ms, one call for a
        case slower than that.
    repeat : int, optional
        Timed repeats of each case (default 7).
    warmup : int, optional
        Untimed calls of each case before any timing (default 1).
    stat : {"min", "median"}, optional
        The statistic over the repeats (default the minimum).

    Returns
    -------
    dict of str to float
        Name -> seconds per call, in the order of ``cases``.

    Raises
    ------
    ValueError
        If ``stat`` is unknown, ``repeat`` or ``number`` is below 1, or
        ``warmup`` is negative.
    TypeError
        If a case is not callable.
    """
    if stat not in STATS:
        raise ValueError(f"stat must be one of {sorted(STATS)}, not {stat!r}")
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, not {repeat}")
    if number is not None and number < 1:
        raise ValueError(f"number must be at least 1 or None, not {number}")
    if warmup < 0:
        raise ValueError(f"warmup must be at least 0, not {warmup}")
    for name, fn in cases.items():
        if not callable(fn):
            raise TypeError(f"case {name!r} is not callable: {fn!r}")
    timers = {name: timeit.Timer(fn, timer=_clock) for name, fn in cases.items()}
    for timer in timers.values():
        if warmup:
            timer.timeit(warmup)
    numbers = {name: number if number is not None else _calibrate(timer)
               for name, timer in timers.items()}
    times = {name: [] for name in timers}
    for _ in range(repeat):
        for name, timer in timers.items():
            times[name].append(timer.timeit(numbers[name]) / numbers[name])
    reduce = STATS[stat]
    return {name: reduce(ts) for name, ts in times.items()}


@dataclass
class Case:
    fn: object                 # zero-argument callable, returns the answer
    per_call: int = 1          # operations per call (C loops repeat inside)
    extra: dict = field(default_factory=dict)   # reported alongside (bytes/frame...)
    rounds: int | None = None  # fixed rounds for slow, one-shot cases
    answer: object = None      # when what is timed returns no answer (a build)

    def result(self):
        """The numeric answer, compared across implementations by the tests."""
        return self.answer() if self.answer is not None else self.fn()


@dataclass
class Skip:
    reason: str


#: (operation, size, implementation) -> reason, filled as skipped cases are met.
SKIPPED = {}



# -- data -----------------------------------------------------------------------------

def random_rotation(rng, n):
    """``n`` uniformly random rotation matrices (QR of Gaussian matrices)."""
    q, r = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q *= np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    det = np.linalg.det(q)
    q[:, :, 0] *= det[:, None]          # det +1
    return q


def random_tfs(n, seed=SEED):
    """``n`` random rigid 4x4 transforms (seeded)."""
    rng = np.random.default_rng(seed)
    tfs = np.zeros((n, 4, 4))
    tfs[:, :3, :3] = random_rotation(rng, n)
    tfs[:, :3, 3] = rng.uniform(-1.0, 1.0, (n, 3))
    tfs[:, 3, 3] = 1.0
    return [np.ascontiguousarray(t) for t in tfs]


class Chain:
    """One chain of ``depth`` frames under the world, built for every library."""

    def __init__(self, depth, seed=SEED):
        self.depth = depth
        self.tfs = random_tfs(depth, seed)
        self.frames = []
        cs = WCS
        for t in self.tfs:
            cs = Coordsys(cs, t)
            self.frames.append(cs)
        self.leaf = cs
