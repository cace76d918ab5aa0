"""Named frames in time (docs/design.md, "Named frames and robot models").

Stamped ``Frames.set``/``lookup``/``poses``, ``can_lookup``, ``set_msg``,
``clear_history`` and ``Model.set_q(q, stamp=)``.  Interpolated values are
checked against a NumPy model written here: SciPy's ``Slerp`` for rotations
and a linear translation, composed along the path by matrix products.
"""

import math
import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp
from test_urdf import ARM, reference_poses

import ninpos
from ninpos import (
    WCS,
    ConnectivityError,
    Coordsys,
    ExtrapolationError,
    Frames,
    load_urdf,
    mapCS,
    transforms,
)
from ninpos.io import ros_stamp


def rigid(rng):
    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.normal(size=3)
    return m


def interp(stamps, tfs, t):
    """The NumPy model of ``tf_at``: SciPy ``Slerp`` and linear translation."""
    stamps = np.asarray(stamps, dtype=float)
    tfs = np.asarray(tfs)
    rot = Slerp(stamps, Rotation.from_matrix(tfs[:, :3, :3]))([t]).as_matrix()[0]
    m = np.eye(4)
    m[:3, :3] = rot
    for k in range(3):
        m[k, 3] = np.interp(t, stamps, tfs[:, k, 3])
    return m


class Model:
    """Frames as plain dicts: parent and samples of each frame."""

    def __init__(self):
        self.parent = {}
        self.samples = {}

    def set(self, child, parent, tf, stamp):
        if self.parent.get(child) != parent:
            self.samples[child] = {}
        self.parent[child] = parent
        self.samples[child][stamp] = tf

    def local(self, name, t):
        s = self.samples[name]
        ks = sorted(s)
        return interp(ks, [s[k] for k in ks], t)

    def world(self, name, t):
        m = np.eye(4)
        while name in self.parent:
            m = self.local(name, t) @ m
            name = self.parent[name]
        return m


@pytest.fixture
def stamped():
    rng = np.random.default_rng(7)
    fr, ref = Frames(), Model()
    for parent, child in [("world", "base"), ("base", "arm"), ("arm", "cam"),
                          ("world", "odom")]:
        for t in (3.0, 1.0, 2.0, 4.5):          # out of order, as messages arrive
            tf = rigid(rng)
            fr.set(child, parent, tf, stamp=t)
            ref.set(child, parent, tf, t)
    return fr, ref


def test_frames_cache_time():
    fr = Frames(cache_time=2.5)
    assert fr.cache_time == 2.5
    assert fr.add("a", "world").cache_time == 2.5
    assert fr.set("b", "a", np.eye(4)).cache_time == 2.5
    assert fr.set("c", "unknown", np.eye(4)).cache_time == 2.5
    assert fr["unknown"].cache_time == 2.5
    assert Frames().add("a", "world").cache_time == 10.0
    assert Frames(cache_time=math.inf).add("a", "world").cache_time == math.inf
    for bad in (float("nan"), -1.0):
        with pytest.raises(ValueError, match="cache_time"):
            Frames(cache_time=bad)
    g = pickle.loads(pickle.dumps(fr))
    assert g.cache_time == 2.5 and g.add("d", "world").cache_time == 2.5


def test_stamped_lookup_matches_numpy_model(stamped):
    fr, ref = stamped
    for t in (1.0, 1.3, 2.0, 2.77, 4.5):
        for target, source in [("world", "cam"), ("odom", "cam"), ("cam", "odom"),
                               ("arm", "base")]:
            got = fr.lookup(target, source, stamp=t)
            want = np.linalg.inv(ref.world(target, t)) @ ref.world(source, t)
            np.testing.assert_allclose(got.tf, want, atol=1e-12)
            assert got.stamp == t
    # the present is the newest sample of each frame
    np.testing.assert_allclose(fr.lookup("world", "cam").tf, ref.world("cam", 4.5), atol=1e-12)
    assert fr.lookup("world", "cam", stamp="latest").stamp == 4.5


def test_stamped_lookup_extrapolation_and_can_lookup(stamped):
    fr, _ = stamped
    with pytest.raises(ExtrapolationError, match="cam"):
        fr.lookup("world", "cam", stamp=0.5)
    assert fr.can_lookup("world", "cam", stamp=1.5)
    assert fr.can_lookup("world", "cam")
    assert not fr.can_lookup("world", "cam", stamp=5.0)
    assert not fr.can_lookup("world", "nope")            # KeyError is a LookupError
    fr.set("x", "floating", np.eye(4))
    with pytest.raises(ConnectivityError):
        fr.lookup("world", "x")
    assert not fr.can_lookup("world", "x")
    assert fr.can_lookup("floating", "x")
    with pytest.raises(ValueError, match="stamp"):
        fr.can_lookup("world", "cam", stamp=float("nan"))


def test_time_travel(stamped):
    fr, ref = stamped
    got = fr.lookup("cam", "cam", stamp=4.0, src_stamp=1.5, fixed="odom")
    want = (np.linalg.inv(ref.world("cam", 4.0)) @ ref.world("odom", 4.0)
            @ np.linalg.inv(ref.world("odom", 1.5)) @ ref.world("cam", 1.5))
    np.testing.assert_allclose(got.tf, want, atol=1e-12)
    with pytest.raises(KeyError):
        fr.lookup("cam", "cam", stamp=4.0, src_stamp=1.5, fixed="nope")
    fr.set("x", "floating", np.eye(4), stamp=2.0)
    with pytest.raises(ConnectivityError):
        fr.lookup("cam", "cam", stamp=2.0, src_stamp=2.0, fixed="x")


def test_stamped_poses(stamped):
    fr, ref = stamped
    fr["arm"].lock()                      # locks are not used by stamped poses
    for t in (1.0, 2.5, 4.5):
        p = fr.poses(stamp=t)
        for k, name in enumerate(fr.names):
            want = np.eye(4) if name == "world" else ref.world(name, t)
            np.testing.assert_allclose(p[k], want, atol=1e-12)
    sel = fr.poses(names=["cam", "base"], stamp=2.5)
    np.testing.assert_allclose(sel[0], ref.world("cam", 2.5), atol=1e-12)
    out = np.full((len(fr), 4, 4), 7.0)
    with pytest.raises(ExtrapolationError):
        fr.poses(out=out, stamp=9.0)
    assert (out == 7.0).all()                       # untouched
    assert fr.poses(out=out, stamp=2.0) is out
    with pytest.raises(ValueError, match="stamp"):
        fr.poses(stamp=float("inf"))
    with pytest.raises(KeyError):
        fr.poses(names=["nope"], stamp=2.0)


def test_set_stamp_records_samples_and_present_follows_newest():
    fr = Frames()
    a, b = transforms.translation([1.0, 0, 0]), transforms.translation([2.0, 0, 0])
    cs = fr.set("f", "world", b, stamp=2.0)
    fr.set("f", "world", a, stamp=1.0)              # older: recorded, present unchanged
    np.testing.assert_array_equal(cs.tf, b)
    stamps, tfs = cs.history()
    np.testing.assert_array_equal(stamps, [1.0, 2.0])
    np.testing.assert_array_equal(tfs[0], a)
    fr.set("f", "world", a, stamp=100.0)            # prunes what is > 10 s older
    np.testing.assert_array_equal(cs.history()[0], [100.0])
    fr.set("f", "world", b, stamp=50.0)             # too old on arrival: not recorded
    np.testing.assert_array_equal(cs.history()[0], [100.0])
    np.testing.assert_array_equal(cs.tf, a)


def test_reparent_clears_history_and_rejections_change_nothing():
    fr = Frames()
    fr.add("a", "world")
    cs = fr.set("f", "world", np.eye(4), stamp=1.0)
    fr.set("f", "world", np.eye(4), stamp=2.0)
    fr.set("f", "a", transforms.translation([0, 1.0, 0]), stamp=3.0)
    assert fr.parent_of("f") == "a"
    np.testing.assert_array_equal(cs.history()[0], [3.0])
    fr.set("f", "world", np.eye(4))                 # re-parent without a stamp: cleared too
    assert len(cs.history()[0]) == 0
    fr.set("f", "world", np.eye(4), stamp=4.0)
    fr.add("h", "f")
    before = (fr.names, cs.history()[0].copy(), cs.tf.copy(), len(fr))
    for bad, err in [(dict(stamp=float("nan")), ValueError), (dict(stamp=math.inf), ValueError),
                     (dict(stamp="latest"), (TypeError, ValueError))]:
        with pytest.raises(err):
            fr.set("f", "newparent", 2 * np.eye(4), **bad)
        with pytest.raises(err):
            fr.set("g", "world", np.eye(4), **bad)
    with pytest.raises(ValueError):
        fr.set("f", "world", np.full((4, 4), np.nan), stamp=5.0)
    with pytest.raises(ValueError):
        fr.set("f", "h", np.eye(4), stamp=5.0)      # a cycle
    assert "newparent" not in fr and "g" not in fr
    after = (fr.names, cs.history()[0], cs.tf, len(fr))
    assert before[0] == after[0] and before[3] == after[3]
    np.testing.assert_array_equal(before[1], after[1])
    np.testing.assert_array_equal(before[2], after[2])
    assert fr.parent_of("f") == "world"


def test_clear_history():
    fr = Frames()
    for t in (1.0, 2.0):
        fr.set("a", "world", transforms.translation([t, 0, 0]), stamp=t)
        fr.set("b", "a", transforms.translation([0, t, 0]), stamp=t)
    present = fr.poses()
    fr.clear_history()
    for name in ("a", "b"):
        assert len(fr[name].history()[0]) == 0
    np.testing.assert_array_equal(fr.poses(), present)
    np.testing.assert_array_equal(fr.lookup("world", "b", stamp=-5.0).tf, present[2])


def msg(parent, child, sec, nanosec, t=(1.0, 2.0, 3.0), q=(0.0, 0.0, 0.0, 1.0)):
    return {"header": {"frame_id": parent, "stamp": {"sec": sec, "nanosec": nanosec}},
            "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", t, strict=True)),
                          "rotation": dict(zip("xyzw", q, strict=True))}}


class Obj:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def test_set_msg_dict_object_static_and_slash():
    fr = Frames(cache_time=math.inf)
    q = Rotation.from_euler("z", 0.3).as_quat()
    cs = fr.set_msg(msg("/world", "/base", 1_700_000_000, 123_456_789, q=q))
    assert fr.parent_of("base") == "world" and "/base" not in fr
    t = ros_stamp(1_700_000_000, 123_456_789)
    np.testing.assert_array_equal(cs.history()[0], [t])
    want = transforms.from_quaternion(q, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(fr.lookup("world", "base", stamp=t).tf, want)
    # rospy-style object with secs/nsecs
    m = Obj(header=Obj(frame_id="base", stamp=Obj(secs=1_700_000_001, nsecs=5)),
            child_frame_id="cam",
            transform=Obj(translation=Obj(x=0.0, y=0.0, z=1.0),
                          rotation=Obj(x=0.0, y=0.0, z=0.0, w=1.0)))
    cam = fr.set_msg(m)
    np.testing.assert_array_equal(cam.history()[0], [ros_stamp(1_700_000_001, 5)])
    st = fr.set_msg(msg("base", "laser", 0, 0), static=True)
    assert len(st.history()[0]) == 0
    np.testing.assert_array_equal(st.tf[:3, 3], [1.0, 2.0, 3.0])


@pytest.mark.parametrize("mutate, field", [
    (lambda m: m.pop("child_frame_id"), "child_frame_id"),
    (lambda m: m["header"].pop("stamp"), "header.stamp"),
    (lambda m: m["header"].pop("frame_id"), "header.frame_id"),
    (lambda m: m["header"].__setitem__("frame_id", 3), "header.frame_id"),
    (lambda m: m["header"]["stamp"].__setitem__("nanosec", 2.5), "header.stamp"),
    (lambda m: m["header"]["stamp"].__setitem__("nanosec", -1), "nanosec"),
    (lambda m: m["transform"]["rotation"].__setitem__("w", 3.0), "rotation"),
    (lambda m: m["transform"]["translation"].pop("y"), "translation.y"),
])
def test_set_msg_rejects_and_changes_nothing(mutate, field):
    fr = Frames()
    fr.set_msg(msg("world", "base", 1, 0))
    before = fr.names
    m = msg("base", "cam", 2, 0)
    mutate(m)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        fr.set_msg(m)
    assert fr.names == before


def test_model_set_q_stamp_is_a_joint_states_stream():
    mdl = load_urdf(ARM)
    rng = np.random.default_rng(3)
    qs = {t: mdl.random_q(rng) for t in (0.0, 1.0, 2.0)}
    for t in (2.0, 0.0, 1.0):
        mdl.set_q(qs[t], stamp=t)
    np.testing.assert_array_equal(mdl.q, qs[2.0])        # present: the newest
    moved = {j.child for j in mdl.joints if j.type in ("revolute", "continuous", "prismatic")}
    still = [n for n in mdl.names if n not in moved]
    for name in moved:
        np.testing.assert_array_equal(mdl[name].history()[0], [0.0, 1.0, 2.0])
    for name in still:
        assert len(mdl[name].history()[0]) == 0
    for t, q in qs.items():
        ref = reference_poses(mdl, q)
        p = mdl.poses(stamp=t)
        for k, name in enumerate(mdl.names):
            np.testing.assert_allclose(p[k], ref[name], atol=1e-12)
    present = mdl.poses()
    with pytest.raises(ValueError, match="stamp"):
        mdl.poses(qs[0.0], stamp=1.0)
    with pytest.raises(ValueError):
        mdl.set_q(qs[0.0], stamp=float("nan"))
    with pytest.raises(ValueError):
        mdl.set_q(np.zeros(mdl.nq + 1), stamp=3.0)
    for name in moved:
        np.testing.assert_array_equal(mdl[name].history()[0], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(mdl.poses(), present)
    np.testing.assert_array_equal(mdl.q, qs[2.0])


def test_model_mimic_links_follow_stamped_q():
    doc = ("<robot name='m'><link name='a'/><link name='b'/><link name='c'/>"
           "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/>"
           "<axis xyz='0 0 1'/><limit lower='-3' upper='3'/></joint>"
           "<joint name='j2' type='revolute'><parent link='a'/><child link='c'/>"
           "<axis xyz='0 0 1'/><limit lower='-3' upper='3'/>"
           "<mimic joint='j1' multiplier='2' offset='0.1'/></joint></robot>")
    mdl = ninpos.load_urdf(doc)
    mdl.set_q([0.2], stamp=1.0)
    mdl.set_q([0.4], stamp=2.0)
    np.testing.assert_array_equal(mdl["c"].history()[0], [1.0, 2.0])
    got = mdl.lookup("a", "c", stamp=1.5).tf
    want = np.eye(4)
    want[:3, :3] = Rotation.from_euler("z", 2 * 0.3 + 0.1).as_matrix()
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_stamped_poses_read_only_the_selection_and_its_ancestors(stamped):
    """One pass over the selected frames and their ancestors (docs/design.md,
    "Named frames and robot models"): a frame elsewhere without data at the
    stamp does not stop it; asked for, it raises naming that frame."""
    fr, ref = stamped
    rng = np.random.default_rng(11)
    fr.set("late", "odom", rigid(rng), stamp=4.0)       # no data before 4.0
    fr.set("late", "odom", rigid(rng), stamp=4.5)
    got = fr.poses(names=["cam", "arm"], stamp=2.0)
    np.testing.assert_allclose(got[0], ref.world("cam", 2.0), atol=1e-12)
    np.testing.assert_allclose(got[1], ref.world("arm", 2.0), atol=1e-12)
    out = np.full((len(fr), 4, 4), 7.0)
    with pytest.raises(ExtrapolationError, match="late"):
        fr.poses(out=out, stamp=2.0)
    assert (out == 7.0).all()
    whole = fr.poses(stamp=4.2)        # every frame has data here
    for k, name in enumerate(fr.names):
        np.testing.assert_allclose(whole[k], fr[name].tf_to_WCS(stamp=4.2), atol=1e-12)


def test_stamped_poses_of_frames_under_an_unregistered_parent():
    """A root of the registry whose parent is a node outside it walks that
    node's history too."""
    rng = np.random.default_rng(5)
    outside = Coordsys(WCS, rigid(rng))
    outside.set_tf(rigid(rng), stamp=1.0)
    outside.set_tf(rigid(rng), stamp=3.0)
    fr = Frames()
    fr.add("a", "world", rigid(rng)).set_parent(outside)
    fr.set("b", "a", rigid(rng), stamp=1.0)
    fr.set("b", "a", rigid(rng), stamp=3.0)
    for t in (1.0, 2.2, 3.0):
        got = fr.poses(stamp=t)
        for k, name in enumerate(fr.names):
            want = (np.eye(4) if name == "world" else
                    mapCS(fr[name], WCS, stamp=t).tf)
            np.testing.assert_allclose(got[k], want, atol=1e-12)
    with pytest.raises(ExtrapolationError):
        fr.poses(stamp=0.5)
