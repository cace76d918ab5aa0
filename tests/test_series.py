"""Series of samples in one call: ``Coordsys.set_tf_series``,
``Frames.set_series`` and ``Frames.lookup_series`` (docs/design.md, "Named
frames and robot models").

Each is the same as a loop of the single calls (``set_tf``, ``Frames.set``,
``Frames.lookup``), which is what these tests compare with, exactly
(``np.array_equal``): histories, present transforms, interpolation, frame
names, parents, connectivity, and what a rejected call leaves (nothing).
"""

import numpy as np
import pytest

from ninpos import WCS, ConnectivityError, Coordsys, ExtrapolationError, Frames, tf_series, traits

from helpers import affine, planar, rigid

KINDS = [traits.Rigid3, traits.Affine3, traits.Offset3, traits.Rigid2]


def random_of(tr, rng):
    if tr is traits.Rigid3:
        return rigid(rng)
    if tr is traits.Affine3:
        return affine(rng)
    if tr is traits.Rigid2:
        return planar(rng)
    return rng.normal(size=3)


def series(tr, rng, n, *, dup=0.0, order="random"):
    """n stamps (some repeated when dup > 0) and transforms of tr."""
    stamps = np.round(rng.uniform(0.0, 20.0, size=n), 1 if dup else 6)
    if order == "sorted":
        stamps = np.sort(stamps)
    tfs = np.stack([random_of(tr, rng) for _ in range(n)]) if n else \
        np.empty((0,) + tr.tf_shape)
    return stamps, tfs


def frame(tr, cache_time=10.0, rng=None, pre=0):
    cs = Coordsys(WCS, random_of(tr, rng) if rng is not None else tr.identity(),
                  traits=tr)
    cs.cache_time = cache_time
    for k in range(pre):
        cs.set_tf(random_of(tr, rng), stamp=float(k))
    return cs


def same(a, b):
    sa, ta = a.history()
    sb, tb = b.history()
    return (np.array_equal(sa, sb) and np.array_equal(ta, tb)
            and np.array_equal(a.tf, b.tf) and a.cache_time == b.cache_time)


# -- Coordsys.set_tf_series -----------------------------------------------------------

@pytest.mark.parametrize("tr", KINDS, ids=lambda t: t.name)
@pytest.mark.parametrize("order", ["sorted", "random"])
@pytest.mark.parametrize("dup", [0.0, 1.0])
@pytest.mark.parametrize("cache_time", [float("inf"), 10.0, 2.5, 0.0])
def test_set_tf_series_is_a_loop_of_set_tf(tr, order, dup, cache_time):
    rng = np.random.default_rng(hash((tr.name, order, dup, cache_time)) % 2**32)
    for pre in (0, 5):
        stamps, tfs = series(tr, rng, 60, dup=dup, order=order)
        seed = int(rng.integers(1 << 30))
        a = frame(tr, cache_time, np.random.default_rng(seed), pre)
        b = frame(tr, cache_time, np.random.default_rng(seed), pre)
        assert same(a, b)
        got = a.set_tf_series(stamps, tfs)
        want = sum(bool(b.set_tf(tfs[k], stamp=stamps[k])) for k in range(len(stamps)))
        assert got == want
        assert same(a, b)
        s, _ = a.history()
        for t in rng.uniform(s[0], s[-1], size=10) if len(s) > 1 else ():
            assert np.array_equal(a.tf_at(t), b.tf_at(t))   # the same keys too


def test_set_tf_series_appends_after_existing_samples_and_in_calls():
    rng = np.random.default_rng(1)
    stamps, tfs = series(traits.Rigid3, rng, 90, order="sorted")
    a, b = frame(traits.Rigid3, 3.0), frame(traits.Rigid3, 3.0)
    for chunk in np.array_split(np.arange(90), 4):    # sorted chunks: the appending path
        a.set_tf_series(stamps[chunk], tfs[chunk])
    for k in range(90):
        b.set_tf(tfs[k], stamp=stamps[k])
    assert same(a, b)
    # a chunk that starts at the newest stamp replaces it (not the appending path)
    a.set_tf_series(stamps[-1:], tfs[:1])
    b.set_tf(tfs[0], stamp=stamps[-1])
    assert same(a, b)


def test_set_tf_series_older_than_cache_time_is_not_recorded():
    cs = frame(traits.Rigid3, 1.0)
    m = rigid(np.random.default_rng(2))
    assert cs.set_tf_series([10.0, 8.0, 9.5, 11.0], np.stack([m] * 4)) == 3
    assert list(cs.history()[0]) == [10.0, 11.0]


def test_set_tf_series_empty_does_nothing():
    cs = frame(traits.Rigid3)
    tf0 = cs.tf
    assert cs.set_tf_series([], np.empty((0, 4, 4))) == 0
    assert cs.set_tf_series(np.array([]), []) == 0
    assert np.array_equal(cs.tf, tf0) and len(cs.history()[0]) == 0


@pytest.mark.parametrize("tr", KINDS, ids=lambda t: t.name)
@pytest.mark.parametrize("where", ["start", "middle", "end"])
@pytest.mark.parametrize("what", ["stamp", "tf"])
def test_set_tf_series_names_the_first_bad_index_and_changes_nothing(tr, where, what):
    rng = np.random.default_rng(3)
    stamps, tfs = series(tr, rng, 20)
    k = {"start": 0, "middle": 9, "end": 19}[where]
    if what == "stamp":
        stamps[k] = np.nan
        stamps[-1] = np.inf if k != 19 else stamps[-1]   # a later bad one is not named
    else:
        tfs[k] = np.nan
    a = frame(tr, 10.0, np.random.default_rng(4), pre=3)
    b = frame(tr, 10.0, np.random.default_rng(4), pre=3)
    name = "stamps" if what == "stamp" else "tfs"
    with pytest.raises(ValueError, match=rf"{name}\[{k}\]"):
        a.set_tf_series(stamps, tfs)
    assert same(a, b)


def test_set_tf_series_refuses_a_non_rigid_transform_by_index():
    tfs = np.stack([np.eye(4)] * 3)
    tfs[1, 0, 0] = 2.0
    cs = frame(traits.Rigid3)
    with pytest.raises(ValueError, match=r"tfs\[1\] of Rigid3 rotation part is not orthonormal"):
        cs.set_tf_series([0.0, 1.0, 2.0], tfs)
    assert len(cs.history()[0]) == 0


def test_set_tf_series_bad_shapes_types_and_wcs():
    cs = frame(traits.Rigid3)
    with pytest.raises(ValueError, match="must have shape"):
        cs.set_tf_series([0.0, 1.0], np.stack([np.eye(4)] * 3))
    with pytest.raises(ValueError, match="1-D"):
        cs.set_tf_series([[0.0]], np.stack([np.eye(4)]))
    with pytest.raises(TypeError):
        cs.set_tf_series(["a"], np.stack([np.eye(4)]))
    with pytest.raises(TypeError):
        cs.set_tf_series([0.0], np.ones((1, 4, 4), dtype=complex))
    with pytest.raises(ValueError, match="WCS"):
        Coordsys().set_tf_series([0.0], np.stack([np.eye(4)]))
    assert len(cs.history()[0]) == 0


def test_set_tf_series_takes_integers_and_float32():
    a, b = frame(traits.Offset3), frame(traits.Offset3)
    a.set_tf_series(np.array([3, 1, 2]), np.arange(9, dtype=np.float32).reshape(3, 3))
    for k, t in enumerate([3, 1, 2]):
        b.set_tf(np.arange(9, dtype=np.float32).reshape(3, 3)[k], stamp=t)
    assert same(a, b)


# -- Frames.set_series --------------------------------------------------------------

def frames_state(fr):
    """Everything a loop of ``set`` decides: names in order, parents,
    connectivity, and each frame's history, present tf and cache_time."""
    out = []
    for name in fr:
        cs = fr[name]
        s, t = cs.history()
        out.append((name, fr.parent_of(name), fr.is_connected(name), s.tobytes(),
                    t.tobytes(), cs.tf.tobytes(), cs.cache_time))
    return out


def base_frames(cache_time=10.0):
    fr = Frames(cache_time=cache_time)
    fr.add("base", "world", rigid(np.random.default_rng(7)))
    fr.set("arm", "base", np.eye(4), stamp=0.5)
    fr.set("tool", "hand", np.eye(4))            # "hand": unconnected
    return fr


# (child, parent) of each call: new frames, an unknown parent, the same
# parent again, re-parenting (clears the history), connecting "hand"
CALLS = [("cam", "base"), ("arm", "base"), ("cam", "base"), ("mount", "rail"),
         ("arm", "world"), ("cam", "mount"), ("hand", "arm"), ("arm", "world")]


@pytest.mark.parametrize("cache_time", [10.0, float("inf"), 1.0])
def test_set_series_is_a_loop_of_set(cache_time):
    rng = np.random.default_rng(8)
    a, b = base_frames(cache_time), base_frames(cache_time)
    for child, parent in CALLS:
        stamps, tfs = series(traits.Rigid3, rng, 15, dup=1.0)
        a.set_series(child, parent, stamps, tfs)
        for k in range(len(stamps)):
            b.set(child, parent, tfs[k], stamp=stamps[k])
        assert frames_state(a) == frames_state(b)


def test_set_series_empty_changes_nothing():
    fr = base_frames()
    before = frames_state(fr)
    assert fr.set_series("new", "world", [], np.empty((0, 4, 4))) is None
    assert fr.set_series("tool", "world", [], np.empty((0, 4, 4))) == fr["tool"]
    assert fr.set_series("tool", "hand", [], np.empty((0, 4, 4))) == fr["tool"]
    assert frames_state(fr) == before


@pytest.mark.parametrize("child, parent", [("cam", "base"), ("arm", "base"),
                                           ("arm", "world"), ("mount", "rail")])
def test_set_series_rejected_changes_nothing(child, parent):
    rng = np.random.default_rng(9)
    fr = base_frames()
    before = frames_state(fr)
    stamps, tfs = series(traits.Rigid3, rng, 10)
    tfs[6] = np.nan
    with pytest.raises(ValueError, match=r"tfs\[6\]"):
        fr.set_series(child, parent, stamps, tfs)
    stamps[3] = np.inf
    with pytest.raises(ValueError, match=r"stamps\[3\]"):
        fr.set_series(child, parent, stamps, tfs)
    with pytest.raises(ValueError, match="shape"):
        fr.set_series(child, parent, stamps[:4], tfs)
    assert frames_state(fr) == before


def test_set_series_refuses_cycles_root_and_self_and_changes_nothing():
    fr = base_frames()
    before = frames_state(fr)
    one = (np.array([1.0]), np.eye(4)[None])
    with pytest.raises(ValueError, match="cycle"):
        fr.set_series("base", "arm", *one)
    with pytest.raises(ValueError, match="root"):
        fr.set_series("world", "base", *one)
    with pytest.raises(ValueError, match="own parent"):
        fr.set_series("arm", "arm", *one)
    with pytest.raises(TypeError):
        fr.set_series(3, "arm", *one)
    assert frames_state(fr) == before


# -- Frames.lookup_series -----------------------------------------------------------

def moving_frames(rng):
    fr = Frames(cache_time=float("inf"))
    for child, parent in [("base", "world"), ("arm", "base"), ("cam", "arm")]:
        stamps, tfs = series(traits.Rigid3, rng, 40, order="sorted")
        stamps[0], stamps[-1] = 0.0, 20.0
        fr.set_series(child, parent, stamps, tfs)
    fr.add("laser", "base", rigid(rng))
    return fr


@pytest.mark.parametrize("target, source", [("world", "cam"), ("cam", "world"),
                                            ("laser", "cam"), ("cam", "laser"),
                                            ("arm", "arm")])
def test_lookup_series_is_tf_series_and_per_stamp_lookup(target, source):
    rng = np.random.default_rng(10)
    fr = moving_frames(rng)
    stamps = rng.uniform(0.0, 20.0, size=50)
    stamps[::7] = fr["arm"].history()[0][:8]            # samples exactly, too
    got = fr.lookup_series(target, source, stamps)
    assert np.array_equal(got, tf_series(fr[source], fr[target], stamps))
    want = np.stack([fr.lookup(target, source, stamp=t).tf for t in stamps])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    out = np.empty_like(got)
    assert fr.lookup_series(target, source, stamps, out=out) is out
    assert np.array_equal(out, got)


def test_lookup_series_connectivity_extrapolation_and_names():
    rng = np.random.default_rng(11)
    fr = moving_frames(rng)
    fr.set("tool", "hand", np.eye(4))              # "hand" is unconnected
    with pytest.raises(ConnectivityError, match="hand"):
        fr.lookup_series("world", "tool", [1.0])
    with pytest.raises(ConnectivityError):
        fr.lookup("world", "tool", stamp=1.0)      # as lookup
    assert fr.lookup_series("hand", "tool", [1.0, 2.0]).shape == (2, 4, 4)
    out = np.full((2, 4, 4), 7.0)
    with pytest.raises(ExtrapolationError):
        fr.lookup_series("world", "cam", [1.0, 25.0], out=out)
    assert (out == 7.0).all()
    with pytest.raises(KeyError):
        fr.lookup_series("world", "nope", [1.0])
