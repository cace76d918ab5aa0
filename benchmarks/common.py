"""What the benchmark cases and the Cython consumer share: the case records
and the seeded data (imported by ``benchmarks.cases`` and ``benchmarks.capi``,
which do not import each other)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ninpos import WCS, Coordsys

SEED = 20240611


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
