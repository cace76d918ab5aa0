"""Interop with SciPy rotations and rigid transforms and with ROS transform
messages, checked against SciPy, pytransform3d and rosbags' message classes
(docs/design.md, "Chunked clouds and interop")."""

import copy
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy
import scipy.spatial.transform as sst
from scipy.spatial.transform import Rotation

from ninpos import WCS, Bridge, Coordsys, Offset3, mapCS, transforms

from helpers import rigid

PEERS = "pip install 'ninpos[test-peers]'"


@pytest.fixture(scope="module")
def ros():
    """rosbags' ROS 2 message classes, the reference messages."""
    typesys = pytest.importorskip("rosbags.typesys", reason=f"needs rosbags ({PEERS})")
    types = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE).types
    return SimpleNamespace(
        Transform=types["geometry_msgs/msg/Transform"],
        Stamped=types["geometry_msgs/msg/TransformStamped"],
        Vector3=types["geometry_msgs/msg/Vector3"],
        Quaternion=types["geometry_msgs/msg/Quaternion"],
        Header=types["std_msgs/msg/Header"],
        Time=types["builtin_interfaces/msg/Time"])


#: RigidTransform appeared in SciPy 1.16 (1.15 is the newest for Python 3.10):
#: what needs it is tested where SciPy has it.
RigidTransform = getattr(sst, "RigidTransform", None)
needs_rigid_transform = pytest.mark.skipif(
    RigidTransform is None, reason=f"SciPy {scipy.__version__} has no RigidTransform")


def _embed(r, t=(0.0, 0.0, 0.0)):
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


# -- SciPy --------------------------------------------------------------------------

@needs_rigid_transform
def test_from_scipy_one_and_many():
    pr = pytest.importorskip("pytransform3d.rotations", reason=f"needs pytransform3d ({PEERS})")
    r = Rotation.random(5, rng=1)
    t = np.random.default_rng(1).normal(size=(5, 3))
    one = transforms.from_scipy(r[2])
    assert one.shape == (4, 4) and one.dtype == np.float64
    np.testing.assert_allclose(one, _embed(pr.matrix_from_quaternion(
        np.roll(r[2].as_quat(), 1))), atol=1e-12)                # pytransform3d: (w, x, y, z)
    many = transforms.from_scipy(r)
    assert many.shape == (5, 4, 4)
    for i in range(5):
        np.testing.assert_allclose(many[i], _embed(r[i].as_matrix()), atol=1e-15)
    rt = RigidTransform.from_components(t, r)
    np.testing.assert_allclose(transforms.from_scipy(rt), rt.as_matrix(), atol=0)
    np.testing.assert_allclose(transforms.from_scipy(rt[3]),
                               _embed(r[3].as_matrix(), t[3]), atol=1e-12)
    assert transforms.from_scipy(Rotation.from_quat([[0, 0, 0, 1]])).shape == (1, 4, 4)
    assert transforms.from_scipy(RigidTransform.identity()).shape == (4, 4)


@pytest.mark.parametrize("bad", [np.eye(4), None, "x", Rotation.random(rng=0).as_quat()])
def test_from_scipy_refuses_other_objects(bad):
    with pytest.raises(TypeError, match="Rotation or RigidTransform"):
        transforms.from_scipy(bad)


@needs_rigid_transform
def test_to_scipy_round_trips_and_takes_mappings():
    rng = np.random.default_rng(2)
    tfs = np.stack([rigid(rng) for _ in range(4)])
    keep = tfs.copy()
    rt = transforms.to_scipy(tfs[0])
    assert isinstance(rt, RigidTransform) and rt.single
    np.testing.assert_allclose(rt.as_matrix(), tfs[0], atol=1e-12)
    np.testing.assert_allclose(rt.apply([1.0, 2.0, 3.0]),
                               tfs[0][:3, :3] @ [1.0, 2.0, 3.0] + tfs[0][:3, 3], atol=1e-12)
    stack = transforms.to_scipy(tfs)
    assert not stack.single and len(stack) == 4
    np.testing.assert_allclose(stack.as_matrix(), tfs, atol=1e-12)
    np.testing.assert_allclose(transforms.from_scipy(stack), tfs, atol=1e-12)
    np.testing.assert_array_equal(tfs, keep)
    a = Coordsys(WCS, tfs[1])
    b = Coordsys(a, tfs[2])
    for m in (mapCS(b, WCS), Bridge(b, WCS)):
        np.testing.assert_allclose(transforms.to_scipy(m).as_matrix(), tfs[1] @ tfs[2],
                                   atol=1e-12)


@needs_rigid_transform
def test_to_scipy_refuses_what_is_not_rigid():
    rng = np.random.default_rng(3)
    good = rigid(rng)
    scaled = good.copy()
    scaled[:3, :3] *= 2.0
    nan = good.copy()
    nan[0, 3] = np.nan
    row = good.copy()
    row[3, 0] = 0.5
    mirror = good @ np.diag([1.0, 1.0, -1.0, 1.0])
    for bad in (scaled, nan, row, mirror):
        keep = bad.copy()
        with pytest.raises(ValueError, match="tf is not a rigid transform"):
            transforms.to_scipy(bad)
        with pytest.raises(ValueError, match=r"tf\[1\] is not a rigid transform"):
            transforms.to_scipy(np.stack([good, bad]))
        np.testing.assert_array_equal(bad, keep)     # NaN compares equal here
    for shape in ((3, 3), (4,), (2, 3, 4), (1, 1, 4, 4)):
        with pytest.raises(ValueError, match=r"shape \(4, 4\) or \(N, 4, 4\)"):
            transforms.to_scipy(np.zeros(shape))
    with pytest.raises(TypeError, match="real"):
        transforms.to_scipy(np.full((4, 4), "a"))
    off = Coordsys(WCS, [1.0, 2.0, 3.0], traits=Offset3)
    with pytest.raises(ValueError, match="shape"):
        transforms.to_scipy(mapCS(off, WCS))


# -- ROS messages -------------------------------------------------------------------

def _msg_dict(t, q):
    return {"translation": dict(zip("xyz", t, strict=True)),
            "rotation": dict(zip("xyzw", q, strict=True))}


def _ros_msg(ros, t, q):
    return ros.Transform(translation=ros.Vector3(*t), rotation=ros.Quaternion(*q))


def _scipy_ref(t, q):
    return _embed(Rotation.from_quat(q).as_matrix(), t)


def test_from_ros_reads_dicts_attributes_and_stamped(ros):
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = Rotation.random(rng=rng).as_quat()
        t = rng.normal(size=3)
        ref = _scipy_ref(t, q)
        stamped = ros.Stamped(header=ros.Header(stamp=ros.Time(sec=1, nanosec=2),
                                                frame_id="map"),
                              child_frame_id="base", transform=_ros_msg(ros, t, q))
        ns = SimpleNamespace(translation=SimpleNamespace(x=t[0], y=t[1], z=t[2]),
                             rotation=SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3]))
        for msg in (_msg_dict(t, q), {"header": {}, "transform": _msg_dict(t, q)},
                    _ros_msg(ros, t, q), stamped, ns, SimpleNamespace(transform=ns)):
            got = transforms.from_ros(msg)
            assert got.shape == (4, 4) and got.dtype == np.float64
            np.testing.assert_allclose(got, ref, atol=1e-12)
    # Integers and numpy scalars are numbers; a slightly denormalised
    # quaternion is normalised as tf2 does.
    np.testing.assert_array_equal(transforms.from_ros(_msg_dict([1, 2, 3], [0, 0, 0, 1])),
                                  transforms.translation([1, 2, 3]))
    q = np.array([0.1, 0.2, 0.3, 0.9])
    q32 = [np.float32(c) for c in q / np.linalg.norm(q) * 1.004]
    np.testing.assert_allclose(transforms.from_ros(_msg_dict([0, 0, 0], q32)),
                               _scipy_ref([0, 0, 0], q), atol=1e-6)


def test_to_ros_is_a_plain_dict_that_reads_back(ros):
    rng = np.random.default_rng(5)
    for _ in range(20):
        tf = rigid(rng)
        d = transforms.to_ros(tf)
        assert set(d) == {"translation", "rotation"}
        assert list(d["translation"]) == ["x", "y", "z"]
        assert list(d["rotation"]) == ["x", "y", "z", "w"]
        assert all(type(v) is float for part in d.values() for v in part.values())
        q = np.array(list(d["rotation"].values()))
        ref = Rotation.from_matrix(tf[:3, :3]).as_quat()
        assert math.isclose(np.linalg.norm(q), 1.0, abs_tol=1e-12)
        np.testing.assert_allclose(q, ref if q @ ref > 0 else -ref, atol=1e-12)
        np.testing.assert_allclose(list(d["translation"].values()), tf[:3, 3], atol=0)
        np.testing.assert_allclose(transforms.from_ros(d), tf, atol=1e-12)
        msg = ros.Transform(translation=ros.Vector3(**d["translation"]),
                            rotation=ros.Quaternion(**d["rotation"]))
        np.testing.assert_allclose(transforms.from_ros(msg), tf, atol=1e-12)
    a = Coordsys(WCS, rigid(rng))
    np.testing.assert_allclose(transforms.from_ros(transforms.to_ros(mapCS(a, WCS))), a.tf,
                               atol=1e-12)


def test_to_ros_refuses_stacks_and_non_rigid():
    with pytest.raises(ValueError, match=r"one \(4, 4\)"):
        transforms.to_ros(np.stack([np.eye(4)] * 2))
    with pytest.raises(ValueError, match="not a rigid transform"):
        transforms.to_ros(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="shape"):
        transforms.to_ros(np.eye(3))


GOOD = _msg_dict([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])


def _without(path):
    msg = copy.deepcopy(GOOD)
    *parents, last = path.split(".")
    node = msg
    for p in parents:
        node = node[p]
    del node[last]
    return msg


def _with(path, value, msg=None):
    msg = copy.deepcopy(GOOD if msg is None else msg)
    *parents, last = path.split(".")
    node = msg
    for p in parents:
        node = node[p]
    node[last] = value
    return msg


@pytest.mark.parametrize("path", ["translation", "rotation", "translation.x",
                                  "translation.z", "rotation.y", "rotation.w"])
def test_from_ros_names_the_missing_field(path):
    msg = _without(path)
    keep = copy.deepcopy(msg)
    with pytest.raises(ValueError, match=rf"no field {path}$"):
        transforms.from_ros(msg)
    stamped = {"transform": msg}
    with pytest.raises(ValueError, match=rf"no field transform\.{path}$"):
        transforms.from_ros(stamped)
    assert msg == keep
    ns = SimpleNamespace(transform=SimpleNamespace(**{
        k: SimpleNamespace(**v) for k, v in msg.items()}))
    with pytest.raises(ValueError, match=rf"no field transform\.{path}$"):
        transforms.from_ros(ns)


@pytest.mark.parametrize("path, value, what", [
    ("translation.x", "1.0", "must be a real number, got str"),
    ("translation.y", None, "must be a real number, got NoneType"),
    ("translation.z", True, "must be a real number, got bool"),
    ("rotation.x", [0.0], "must be a real number, got list"),
    ("rotation.w", complex(1, 0), "must be a real number, got complex"),
    ("translation.x", float("nan"), "is not finite"),
    ("rotation.z", float("inf"), "is not finite"),
])
def test_from_ros_names_the_bad_field(path, value, what):
    with pytest.raises(ValueError, match=rf"field {path} {what}"):
        transforms.from_ros(_with(path, value))
    with pytest.raises(ValueError, match=rf"field transform\.{path} {what}"):
        transforms.from_ros({"transform": _with(path, value)})


@pytest.mark.parametrize("q", [[0, 0, 0, 0], [0, 0, 0, 2], [0.5, 0.5, 0.5, 0.0],
                               [0.0, 0.0, 0.0, 1.006]])
def test_from_ros_refuses_non_unit_quaternions(q):
    with pytest.raises(ValueError, match="field rotation is not a unit quaternion"):
        transforms.from_ros(_msg_dict([0, 0, 0], q))


def test_from_ros_refuses_non_messages():
    for bad in (None, 5, "msg", [1, 2, 3], {}):
        with pytest.raises(ValueError, match="no field translation"):
            transforms.from_ros(bad)
    with pytest.raises(ValueError, match="no field transform.translation"):
        transforms.from_ros({"transform": None})


@needs_rigid_transform
def test_docstring_examples_run():
    import doctest

    import ninpos._interop

    result = doctest.testmod(ninpos._interop, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
