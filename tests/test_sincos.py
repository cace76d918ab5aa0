"""The sine and cosine kernel of the builders and the slerp (docs/design.md,
"Sine and cosine"): within 1 ulp of libm up to 2^20, libm itself beyond,
NaN and inf as libm, on every SIMD path (their bit identity is in
test_simd.py).

The reference is the C library's ``sin`` and ``cos`` through ``math.sin`` and
``math.cos`` (NumPy's own ``np.sin`` may be a SIMD implementation of its
own), called element by element.
"""

import math

import numpy as np
import pytest

import ninpos._node as N
from ninpos._transforms import _sincos

BOUND = 2.0**20
LEVELS = ["portable", *(["avx"] if N._get_simd()[1] == "avx" else [])]

_libm_sin = np.frompyfunc(math.sin, 1, 1)
_libm_cos = np.frompyfunc(math.cos, 1, 1)


def libm(x):
    return _libm_sin(x).astype(np.float64), _libm_cos(x).astype(np.float64)


def ordered(a):
    """float64 bit patterns as integers ordered like the values (-0.0 next
    to +0.0, one apart: the ulp distance is the difference)."""
    i = np.ascontiguousarray(a, dtype=np.float64).view(np.int64)
    return np.where(i < 0, np.int64(-(2**63)) - i, i)


def ulps(a, b):
    return np.abs(ordered(a) - ordered(b))


@pytest.fixture(params=LEVELS)
def level(request):
    previous = N._set_simd(request.param)
    try:
        yield request.param
    finally:
        N._set_simd(previous)


def _check_within_1ulp(x):
    s, c = _sincos(x)
    ls, lc = libm(x)
    bad_s, bad_c = ulps(s, ls) > 1, ulps(c, lc) > 1
    assert not bad_s.any(), (x[bad_s][:5], s[bad_s][:5], ls[bad_s][:5])
    assert not bad_c.any(), (x[bad_c][:5], c[bad_c][:5], lc[bad_c][:5])
    return s, c, ls, lc


def test_dense_grid_within_1ulp_of_libm(level):
    x = np.linspace(-100.0, 100.0, 1_000_003)
    s, c, ls, lc = _check_within_1ulp(x)
    # a 1-ulp difference is the exception, not the rule
    assert (s == ls).mean() > 0.9 and (c == lc).mean() > 0.9


def test_log_grid_up_to_the_bound_within_1ulp_of_libm(level):
    mag = np.geomspace(1e-30, BOUND, 500_000)
    x = np.concatenate([mag, -mag, [BOUND, -BOUND]])
    _check_within_1ulp(x)


def test_next_to_multiples_of_half_pi(level):
    # the reduction cancels there: x - n pi/2 keeps only the low bits
    k = np.unique(np.concatenate([np.arange(-2000, 2001),
                                  np.random.default_rng(1).integers(-667_000, 667_000, 20_000)]))
    p1, p2, p3 = float.fromhex("0x1.921fb544p+0"), float.fromhex("0x1.0b4611a6p-34"), \
        float.fromhex("0x1.3198a2ep-69")
    near = k * p1 + (k * p2 + k * p3)          # the double next to k pi/2, or its neighbour
    x = np.concatenate([np.nextafter(near, -np.inf), near, np.nextafter(near, np.inf)])
    x = x[np.abs(x) <= BOUND]
    _check_within_1ulp(x)
    # the neighbours of pi/4 multiples, where sin and cos change roles
    q = np.arange(-4000, 4001) * (math.pi / 4)
    _check_within_1ulp(np.concatenate([np.nextafter(q, -np.inf), q, np.nextafter(q, np.inf)]))


def test_edges(level):
    tiny = [5e-324, 1e-310, 2.2250738585072014e-308, 1e-200, 2.0**-27, 1e-9]
    x = np.array([0.0, *tiny, *(-t for t in tiny), math.pi / 4, math.pi / 2, math.pi,
                  3 * math.pi / 2, 2 * math.pi, -math.pi / 2])
    s, c, ls, lc = _check_within_1ulp(x)
    assert np.signbit(_sincos(np.array([-0.0]))[0][0])          # sin(-0.0) is -0.0
    assert not np.signbit(_sincos(np.array([0.0]))[0][0])
    assert _sincos(np.array([-0.0]))[1][0] == 1.0
    np.testing.assert_array_equal(s[1:7], tiny)                  # sin(x) = x there
    np.testing.assert_array_equal(c[1:7], 1.0)


def test_beyond_the_bound_is_libm_exactly(level):
    big = [np.nextafter(BOUND, np.inf), 2.0**20 + 0.5, 1e7, 2.0**30 + 1, 1e16, 1e22, 1e300,
           np.finfo(np.float64).max]
    x = np.array(big + [-b for b in big])
    s, c = _sincos(x)
    ls, lc = libm(x)
    assert s.tobytes() == ls.tobytes()
    assert c.tobytes() == lc.tobytes()


def test_nan_and_inf_like_libm(level):
    x = np.array([np.nan, np.inf, -np.inf, 1.0, np.nan])
    s, c = _sincos(x)
    assert np.isnan(s[[0, 1, 2, 4]]).all() and np.isnan(c[[0, 1, 2, 4]]).all()
    assert ulps(s[3:4], [math.sin(1.0)])[0] <= 1 and ulps(c[3:4], [math.cos(1.0)])[0] <= 1
    # one bad lane among good ones changes none of the others
    good = np.linspace(-3, 3, 11)
    mixed = good.copy()
    mixed[[2, 7]] = [np.nan, 1e30]
    sm, cm = _sincos(mixed)
    sg, cg = _sincos(good)
    keep = np.ones(11, bool)
    keep[[2, 7]] = False
    assert sm[keep].tobytes() == sg[keep].tobytes() and cm[keep].tobytes() == cg[keep].tobytes()
    assert (sm[7], cm[7]) == (math.sin(1e30), math.cos(1e30))


def test_every_length_and_alignment_gives_the_same_values(level):
    # blocks of four lanes and the scalar tail agree, at any offset
    x = np.random.default_rng(3).uniform(-50, 50, 37)
    whole = _sincos(x)
    for lo in range(5):
        for hi in range(lo, lo + 9):
            s, c = _sincos(x[lo:hi])
            assert s.tobytes() == whole[0][lo:hi].tobytes()
            assert c.tobytes() == whole[1][lo:hi].tobytes()


def test_rejects_what_is_not_1d():
    with pytest.raises(ValueError, match="1-D"):
        _sincos(np.zeros((2, 2)))
    assert _sincos(np.array([]))[0].shape == (0,)
