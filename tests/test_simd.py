"""SIMD dispatch: every code path gives the results of the portable one.

The walks promise the same bits on every path (same operations in the same
order, no FMA); the float64 cloud kernel too; the float32 one computes in
float32 on every path, within float32 rounding of the float64 result.  The
path is switched with the private ``ninpos._node._set_simd`` (also read from
``NINPOS_SIMD`` at import).
"""

import contextlib
import os
import subprocess
import sys

import numpy as np
import pytest

import ninpos
import ninpos._node as N
from ninpos import WCS, Affine3, Coordsys, HopLimitExceededError, mapCS

from helpers import affine, rigid, world_of

BEST = N._get_simd()[1]
#: The non-portable paths this CPU has (empty: only the portable one exists).
FAST = ["avx"] if BEST == "avx" else []


@contextlib.contextmanager
def simd(level):
    previous = N._set_simd(level)
    try:
        yield
    finally:
        N._set_simd(previous)


def _needs_fast():
    if not FAST:
        pytest.skip("this CPU (or build) has only the portable path: nothing to compare")


def random_tree(rng, n, kind):
    """``n`` frames, random parents, transforms spanning several magnitudes."""
    frames = []
    for i in range(n):
        parent = WCS if i == 0 or rng.random() < 0.05 else frames[rng.integers(len(frames))]
        tf = affine(rng) if kind == "affine" else rigid(rng, scale=10.0 ** rng.uniform(-3, 3))
        frames.append(Coordsys(parent, tf, traits=Affine3 if kind == "affine" else None))
    return frames


@pytest.mark.parametrize("kind", ["rigid", "affine"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_walks_bit_identical_across_paths(kind, seed):
    _needs_fast()
    rng = np.random.default_rng(seed)
    frames = random_tree(rng, 120, kind)
    for cs in rng.choice(frames, 6, replace=False):   # locks end walks early
        cs.lock()
    pairs = [(frames[i], frames[j]) for i, j in rng.integers(len(frames), size=(150, 2))]
    results = {}
    for level in ["portable", *FAST]:
        with simd(level):
            results[level] = (
                [cs.tf_to_WCS().tobytes() for cs in frames],
                [mapCS(a, b).tf.tobytes() for a, b in pairs],
            )
    for level in FAST:
        assert results[level][0] == results["portable"][0], level
        assert results[level][1] == results["portable"][1], level
    # and the common answer is the right one (NumPy product of the locals)
    with simd("portable"):
        for cs in frames[:20]:
            cs_world = np.frombuffer(results["portable"][0][frames.index(cs)]).reshape(4, 4)
            if not cs.locked:
                np.testing.assert_allclose(cs_world, world_of(cs), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("level", ["portable", *FAST])
def test_hop_limit_and_locks_on_every_path(level):
    rng = np.random.default_rng(7)
    root = Coordsys(WCS, rigid(rng))
    a = b = root
    for _ in range(5):
        a = Coordsys(a, rigid(rng))
        b = Coordsys(b, rigid(rng))
    with simd(level):
        with pytest.raises(HopLimitExceededError, match="hop"):
            a.tf_to_WCS(hop_limit=5)
        assert a.tf_to_WCS(hop_limit=6).shape == (4, 4)
        with pytest.raises(HopLimitExceededError, match="hop"):
            mapCS(a, b, hop_limit=4)
        t = mapCS(a, b, hop_limit=5).tf
        root.lock()
        try:
            # a side ending in the world (the lock) joins the other through it
            np.testing.assert_allclose(mapCS(a, b, hop_limit=5).tf, t, atol=1e-12)
            assert a.tf_to_WCS(hop_limit=5).shape == (4, 4)
        finally:
            root.unlock()


def test_set_simd_rejects_unknown_and_unavailable_levels():
    before = N._get_simd()
    with pytest.raises(ValueError, match="must be one of"):
        N._set_simd("sse9")
    if BEST != "avx":
        with pytest.raises(ValueError, match="not available"):
            N._set_simd("avx")
    assert N._get_simd() == before
    with simd("portable"):
        assert N._get_simd() == ("portable", BEST)
    assert N._get_simd() == before


@pytest.mark.parametrize("value, expected", [("portable", "portable"), ("auto", BEST),
                                             ("avx", BEST)])
def test_env_var_read_at_import(value, expected):
    env = dict(os.environ, NINPOS_SIMD=value)
    code = "import ninpos._node as N; print(N._get_simd()[0])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=os.getcwd())
    assert out.stdout.strip() == expected


def test_env_var_unknown_value_warns_and_keeps_auto():
    env = dict(os.environ, NINPOS_SIMD="fast")
    out = subprocess.run([sys.executable, "-W", "always", "-c",
                          "import ninpos._node as N; print(N._get_simd()[0])"],
                         env=env, capture_output=True, text=True, check=True, cwd=os.getcwd())
    assert out.stdout.strip() == BEST
    assert "NINPOS_SIMD ignored" in out.stderr


def _cloud(rng, n, dtype):
    # magnitudes from 1e-3 to 1e3, a few exact zeros and negative zeros
    p = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 3, size=(n, 1))
    if n > 4:
        p[1] = 0.0
        p[3] = -0.0
    return p.astype(dtype)


def _map_ref(tf, p, vector):
    """Independent model: NumPy in float64, translation only for points."""
    q = p.astype(np.float64) @ tf[:3, :3].T
    return q if vector else q + tf[:3, 3]


# sizes around the 4-point (float64) and 8-point (float32) blocks: tails 0..7
SIZES = [0, 1, 3, 4, 5, 7, 8, 9, 15, 16, 17, 1000, 1003]


@pytest.mark.parametrize("vector", [False, True])
def test_cloud_float64_bit_identical_across_paths(vector):
    _needs_fast()
    from ninpos._cloud import map_array
    rng = np.random.default_rng(11)
    for n in SIZES:
        tf = rigid(rng, scale=100.0)
        p = _cloud(rng, n, np.float64)
        with simd("portable"):
            ref = map_array(tf, p, vector=vector)
        for level in FAST:
            with simd(level):
                got = map_array(tf, p, vector=vector)
            assert got.tobytes() == ref.tobytes(), (level, n)
        np.testing.assert_allclose(ref, _map_ref(tf, p, vector), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("vector", [False, True])
def test_cloud_float32_within_float32_rounding_on_every_path(vector):
    from ninpos._cloud import map_array
    rng = np.random.default_rng(12)
    for n in SIZES:
        tf = affine(rng)
        p = _cloud(rng, n, np.float32)
        expected = _map_ref(tf, p, vector)
        # error bound of float32 arithmetic: eps times the sum of the magnitudes
        # of the terms (the transform is rounded to float32 once, then 3 ops)
        scale = np.abs(p.astype(np.float64)) @ np.abs(tf[:3, :3]).T
        if not vector:
            scale += np.abs(tf[:3, 3])
        for level in ["portable", *FAST]:
            with simd(level):
                got = map_array(tf, p, vector=vector)
            assert got.dtype == np.float32
            assert np.all(np.abs(got - expected) <= 8 * np.finfo(np.float32).eps * scale), level


def _at_offset(nbytes, offset, dtype, n):
    """An uninitialised C-contiguous (n, 3) array whose data starts ``offset``
    bytes past a 64-byte boundary."""
    buf = np.empty(nbytes + 128, np.uint8)
    start = (-buf.ctypes.data) % 64 + offset
    return buf[start:start + n * 3 * np.dtype(dtype).itemsize].view(dtype).reshape(n, 3)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_cloud_same_bits_whatever_the_alignment_of_out(dtype):
    # The AVX kernels map a few points one by one until out is 32-byte
    # aligned: every alignment of out and of the input, short clouds, in
    # place, gives the portable path's bits.
    _needs_fast()
    from ninpos._cloud import map_array
    rng = np.random.default_rng(14)
    tf = affine(rng)
    item = np.dtype(dtype).itemsize
    for n in [1, 2, 5, 8, 9, 17, 40]:
        p = _cloud(rng, n, dtype)
        with simd("portable"):
            ref = map_array(tf, p)
        for off_out in range(0, 32, item):
            for off_in in (0, item, 16):
                src = _at_offset(p.nbytes, off_in, dtype, n)
                src[...] = p
                out = _at_offset(p.nbytes, off_out, dtype, n)
                for level in FAST:
                    with simd(level):
                        assert map_array(tf, src, out=out) is out
                    assert out.tobytes() == ref.tobytes(), (level, n, off_in, off_out)
            q = _at_offset(p.nbytes, off_out, dtype, n)
            q[...] = p
            with simd(FAST[0]):
                map_array(tf, q, out=q)            # in place
            assert q.tobytes() == ref.tobytes(), (n, off_out)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("level", ["portable", *FAST])
def test_cloud_in_place_and_out_on_every_path(dtype, level):
    from ninpos._cloud import map_array
    rng = np.random.default_rng(13)
    tf = rigid(rng)
    p = _cloud(rng, 1003, dtype)
    with simd("portable"):
        ref = map_array(tf, p)
    with simd(level):
        q = p.copy()
        assert map_array(tf, q, out=q) is q                  # in place
        np.testing.assert_array_equal(q, ref)
        out = np.full_like(p, np.nan)
        assert map_array(tf, p, out=out) is out
        np.testing.assert_array_equal(out, ref)
        # strided and Fortran-ordered inputs take the general loop: same values
        big = np.zeros((2 * len(p), 3), dtype)
        big[::2] = p
        np.testing.assert_array_equal(map_array(tf, big[::2]), ref)
        np.testing.assert_array_equal(map_array(tf, np.asfortranarray(p)), ref)
        with pytest.raises(ValueError, match="overlaps the input"):
            map_array(tf, p, out=np.lib.stride_tricks.as_strided(p[1:], p.shape, p.strides))


# -- the sine and cosine kernel and what uses it (docs/design.md, "Sine and cosine") --------

def _angles(rng):
    """Arguments for every branch of the kernel: ordinary ones, the
    neighbours of multiples of pi/2 (the long reduction), zeros, subnormals,
    and beyond the polynomial bound, NaN and inf (libm)."""
    k = rng.integers(-600_000, 600_000, 3000)
    near = k * (np.pi / 2)
    return np.concatenate([
        rng.uniform(-100, 100, 4001), near, np.nextafter(near, np.inf),
        np.nextafter(near, -np.inf), [0.0, -0.0, 5e-324, -1e-310, 2.0**-30],
        rng.uniform(-2.0**21, 2.0**21, 500), [2.0**20, np.nextafter(2.0**20, np.inf), 1e300],
        [np.nan, np.inf, -np.inf]])


def test_sincos_bit_identical_across_paths():
    _needs_fast()
    from ninpos._transforms import _sincos
    x = _angles(np.random.default_rng(31))
    rng = np.random.default_rng(32)
    x = np.concatenate([x, rng.permutation(x)])     # bad lanes beside good ones
    with simd("portable"):
        ref = _sincos(x)
    for level in FAST:
        with simd(level):
            got = _sincos(x)
        assert got[0].tobytes() == ref[0].tobytes(), level
        assert got[1].tobytes() == ref[1].tobytes(), level


def _builder_calls(rng, n):
    from ninpos import transforms as tr
    e = rng.uniform(-7, 7, (n, 3))
    e[::5] *= 1e6                         # half angles past the polynomial bound
    v = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 1, (n, 1))
    v[::7] = 0.0
    v[1::7] *= 1e7
    t = rng.normal(size=(n, 3))
    a = rng.uniform(-4, 4, n)
    calls = [lambda: tr.from_rotvec(v), lambda: tr.from_rotvec(v, t),
             lambda: tr.from_rotvec(v, t[0]), lambda: tr.from_rotvec(v[0], t),
             lambda: tr.about_axis([0.3, -0.5, 0.8], a), lambda: tr.about_axis([0, 0, 1], a, t)]
    for seq in ("xyz", "ZYX", "zxz", "XZX", "yx", "Z"):
        k = len(seq)
        calls += [lambda seq=seq, k=k: tr.from_euler(seq, e[:, :k]),
                  lambda seq=seq, k=k: tr.from_euler(seq, e[:, :k], t, degrees=True),
                  lambda seq=seq, k=k: tr.from_euler(seq, e[:, :k], t[0])]
    return calls, e, v, a


@pytest.mark.parametrize("n", [1, 3, 4, 5, 8, 63, 64, 65, 300])
def test_builders_bit_identical_across_paths_and_to_single_calls(n):
    from ninpos import transforms as tr
    rng = np.random.default_rng(40 + n)
    calls, e, v, a = _builder_calls(rng, n)
    with simd("portable"):
        ref = [f().tobytes() for f in calls]
        singles = ([tr.from_rotvec(x) for x in v], [tr.from_euler("xyz", x) for x in e],
                   [tr.about_axis([0.3, -0.5, 0.8], float(x)) for x in a])
    for level in FAST:
        with simd(level):
            got = [f().tobytes() for f in calls]
        for i, (g, r) in enumerate(zip(got, ref, strict=True)):
            assert g == r, (level, i)
    with simd(BEST):      # a stack's row is the single call's result
        assert np.array(singles[0]).tobytes() == tr.from_rotvec(v).tobytes()
        assert np.array(singles[1]).tobytes() == tr.from_euler("xyz", e).tobytes()
        assert np.array(singles[2]).tobytes() == tr.about_axis([0.3, -0.5, 0.8], a).tobytes()


@pytest.mark.parametrize("level", ["portable", *FAST])
def test_tf_series_equals_stamped_mapcs_on_every_path(level):
    from ninpos import tf_series
    rng = np.random.default_rng(50)
    parent, nodes = WCS, []
    for _ in range(4):
        cs = Coordsys(parent, rigid(rng))
        for t in np.concatenate([[0.0, 5.0], rng.uniform(0, 5, 10)]):
            cs.set_tf(rigid(rng), stamp=t)
        nodes.append(cs)
        parent = cs
    other = Coordsys(nodes[1], rigid(rng))
    other.set_tf(rigid(rng), stamp=0.0)
    other.set_tf(rigid(rng), stamp=5.0)
    stamps = np.concatenate([np.sort(rng.uniform(0, 5, 150)), rng.uniform(0, 5, 70)])
    with simd("portable"):
        ref = tf_series(nodes[-1], other, stamps)
    with simd(level):
        got = tf_series(nodes[-1], other, stamps)
        assert got.tobytes() == ref.tobytes()
        for k in range(0, len(stamps), 7):
            assert mapCS(nodes[-1], other, stamp=stamps[k]).tf.tobytes() == got[k].tobytes()


#: A chain of revolute and prismatic joints (the Jacobian's four-lane path):
#: axes along x, y, z and oblique, a mimic with a multiplier, fixed frames
#: between joints and after the last.
JACOBIAN_CHAIN = """<robot name="chain">
  <link name="l0"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <link name="l5"/><link name="l6"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.1 -0.2 0.3"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.3 0" rpy="0.4 0 0"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fixed_a" type="fixed"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.2" rpy="0 0.3 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.05 0 0" rpy="0 0 0.2"/><axis xyz="0 0.8 -0.6"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j4" type="continuous"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 -1 0"/></joint>
  <joint name="j5" type="revolute"><parent link="l5"/><child link="l6"/>
    <origin xyz="0.2 0 0" rpy="0.2 0.1 0"/><axis xyz="0 0 1"/>
    <mimic joint="j1" multiplier="-1.7" offset="0.3"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="l6"/><child link="tip"/>
    <origin xyz="0.01 0.02 0.03" rpy="0.3 0.2 0.1"/></joint>
</robot>
"""


@pytest.mark.parametrize("frame", ["world", "local", "aligned"])
def test_jacobians_bit_identical_across_paths(frame):
    """Model.jacobian(name, Q): four configurations in the lanes of AVX,
    the rest (and the portable path) one by one: the same bits, and those
    of one configuration at a time."""
    _needs_fast()
    model = ninpos.load_urdf(JACOBIAN_CHAIN)
    rng = np.random.default_rng(3)
    Q = np.stack([model.random_q(rng) * 3.0 for _ in range(71)])    # 17 fours and 3 more
    for name in ("l2", "tip"):
        with simd("portable"):
            want = model.jacobian(name, Q, frame=frame)
        for level in FAST:
            with simd(level):
                np.testing.assert_array_equal(model.jacobian(name, Q, frame=frame), want)
        one = np.stack([model.jacobian(name, q, frame=frame) for q in Q])
        np.testing.assert_array_equal(one, want)
        assert np.abs(want).max() > 0.1


#: Every joint type of poses(Q)'s four-lane path: a free root, a ball, hinges
#: about an axis and about an oblique one, a slide, fixed bodies and sites.
LANES_MJCF = """<mujoco><worldbody>
  <body name="torso" pos="0.1 0.2 1.0" euler="10 20 30"><freejoint name="root"/>
    <site name="s0" pos="0.1 0 0"/>
    <body name="b1" pos="0 0.1 0.2"><joint name="ball" type="ball"/>
      <body name="b2" pos="0.2 0 0" euler="0 15 0"><joint name="h1" axis="0 1 0"/>
        <body name="b3" pos="0 0 0.3"><joint name="h2" axis="0.6 0 0.8"/>
          <body name="b4" pos="0.1 0.1 0"><joint name="sl" type="slide" axis="0 0.8 -0.6"/>
            <site name="s1" pos="0 0 0.05" euler="5 0 0"/></body></body></body></body>
    <body name="fixed" pos="0 -0.2 0"><site name="s2"/></body></body>
</worldbody></mujoco>"""


#: A planar joint mid-chain, a floating one under it, and a mimic prismatic.
LANES_PLANAR = """<robot name="planar">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <joint name="hinge" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="slide" type="planar"><parent link="b"/><child link="c"/>
    <origin xyz="0 1 0" rpy="0.5 0 0"/></joint>
  <joint name="fly" type="floating"><parent link="c"/><child link="d"/>
    <origin xyz="1 0 0" rpy="0 0 0.5"/></joint>
  <joint name="push" type="prismatic"><parent link="d"/><child link="e"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0.6 0.8"/>
    <mimic joint="hinge" multiplier="0.5" offset="-0.1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


def _lane_models():
    return [ninpos.load_urdf(JACOBIAN_CHAIN), ninpos.load_urdf(JACOBIAN_CHAIN, floating_base=True),
            ninpos.load_mjcf(LANES_MJCF), ninpos.load_urdf(LANES_PLANAR)]


@pytest.mark.parametrize("B", [1, 4, 7, 70])
def test_poses_q_bit_identical_across_paths(B):
    """Model.poses(Q): four configurations in the lanes of AVX (free, ball,
    planar, revolute, prismatic and mimic joints, a floating base), the rest and the
    portable path one by one: the same bits as one configuration at a time
    and as set_q then poses()."""
    _needs_fast()
    rng = np.random.default_rng(B)
    for model in _lane_models():
        Q = np.stack([model.random_q(rng) * 3.0 for _ in range(B)])
        with simd("portable"):
            want = model.poses(Q)
        for level in FAST:
            with simd(level):
                np.testing.assert_array_equal(model.poses(Q), want)
                out = np.full_like(want, np.nan)
                assert model.poses(Q, out=out) is out
                np.testing.assert_array_equal(out, want)
                every = list(model.names)
                names = [every[-1], every[2], every[-1], every[0]]    # any order, repeats
                picked = want[:, [len(every) - 1, 2, len(every) - 1, 0]]
                np.testing.assert_array_equal(model.poses(Q, names=names), picked)
                few = np.full(picked.shape, np.nan)
                assert model.poses(Q, names=names, out=few) is few
                np.testing.assert_array_equal(few, picked)
                np.testing.assert_array_equal(model.poses(Q[-1], names=names), picked[-1])
        one = np.stack([model.poses(q) for q in Q])
        np.testing.assert_array_equal(one, want)
        for q, w in zip(Q[:5], want[:5], strict=True):
            model.set_q(q)
            np.testing.assert_array_equal(model.poses(), w)
        assert np.abs(want[:, :, :3, 3]).max() > 0.1


@pytest.mark.parametrize("level", ["portable", *FAST])
def test_poses_q_refused_in_lanes(level):
    """A zero quaternion in configuration 6 (the second four of the lanes)
    is refused, naming it, on every path, and ``out`` stays as it was."""
    model = ninpos.load_mjcf(LANES_MJCF)
    rng = np.random.default_rng(5)
    Q = np.stack([model.random_q(rng) for _ in range(9)])
    k = model.q_slice("ball").start
    Q[6, k:k + 4] = 0.0
    out = np.full((9, len(model), 4, 4), 7.0)
    with simd(level):
        with pytest.raises(ValueError, match="configuration 6"):
            model.poses(Q, out=out)
        with pytest.raises(ValueError, match="configuration 6"):
            model.poses(Q)
        with pytest.raises(ValueError, match="configuration 6"):  # a joint no name needs
            model.poses(Q, names=["torso", "site:s0"])
    assert (out == 7.0).all()


@pytest.mark.parametrize("level", ["portable", *FAST])
def test_poses_q_mimic_overflow_refused_in_lanes(level):
    """A mimic value that overflows in configuration 5 is refused, naming
    it, on every path, and ``out`` stays as it was."""
    model = ninpos.load_urdf(JACOBIAN_CHAIN, floating_base=True)
    rng = np.random.default_rng(6)
    Q = np.stack([model.random_q(rng) for _ in range(11)])
    Q[5, model.q_slice("j1")] = 1.5e308     # -1.7 * 1.5e308 + 0.3: -inf
    out = np.full((11, len(model), 4, 4), 7.0)
    with simd(level):
        with pytest.raises(ValueError, match="configuration 5"):
            model.poses(Q, out=out)
        with pytest.raises(ValueError, match="configuration 5"):
            model.poses(Q)
    assert (out == 7.0).all()
