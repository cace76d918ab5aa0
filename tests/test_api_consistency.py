"""One calling convention across the API: options by keyword, the same
arguments named the same way, stamped walks in both directions, and robot
joints as frozen records (README, "API"; docs/design.md, "Time")."""

import copy
import dataclasses
import pickle
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import ninpos
from ninpos import WCS, Coordsys, ExtrapolationError, Frames, Joint, load_urdf, mapCS, transforms

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"


def moving():
    """A frame under the world with samples at 0 and 2 (a turn and a shift
    between them), and a static child."""
    base = Coordsys(WCS, np.eye(4), name="base")
    base.set_tf(transforms.from_euler("z", 0.0, [0.0, 0.0, 0.0]), stamp=0.0)
    base.set_tf(transforms.from_euler("z", 1.2, [2.0, 0.0, 0.0]), stamp=2.0)
    tool = Coordsys(base, transforms.translation([0.0, 1.0, 0.0]), name="tool")
    return base, tool


def test_set_tf_takes_its_stamp_by_keyword_only():
    base, _ = moving()
    before = base.history()
    with pytest.raises(TypeError, match="positional argument"):
        base.set_tf(np.eye(4), 1.0)
    after = base.history()
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[1], before[1])
    assert base.set_tf(np.eye(4), stamp=1.0)


def test_tf_from_WCS_takes_a_stamp_like_tf_to_WCS():
    base, tool = moving()
    # The reference: SciPy's slerp of the two samples, the translation
    # interpolated linearly (the interpolation of docs/design.md, "Time").
    slerp = Slerp([0.0, 2.0], Rotation.from_euler("z", [[0.0], [1.2]]))
    for t in (0.0, 0.5, 1.0, 2.0):
        world_base = np.eye(4)
        world_base[:3, :3] = slerp([t]).as_matrix()[0]
        world_base[:3, 3] = [t, 0.0, 0.0]
        want = np.linalg.inv(world_base @ transforms.translation([0.0, 1.0, 0.0]))
        np.testing.assert_allclose(tool.tf_from_WCS(stamp=t), want, atol=1e-12)
        np.testing.assert_allclose(tool.tf_from_WCS(stamp=t) @ tool.tf_to_WCS(stamp=t),
                                   np.eye(4), atol=1e-12)
    latest = tool.tf_from_WCS(stamp="latest")
    np.testing.assert_allclose(latest, tool.tf_from_WCS(stamp=2.0), atol=0)
    out = np.full((4, 4), 7.0)
    assert tool.tf_from_WCS(stamp=1.0, out=out) is out
    np.testing.assert_array_equal(out, tool.tf_from_WCS(stamp=1.0))
    out[...] = 7.0
    with pytest.raises(ExtrapolationError, match="tf_from_WCS"):
        tool.tf_from_WCS(stamp=3.0, out=out)
    np.testing.assert_array_equal(out, 7.0)


def test_mapcs_and_lookup_take_their_names_as_keywords():
    fr = Frames()
    fr.set("base", "world", transforms.translation([1.0, 0.0, 0.0]))
    fr.set("cam", "base", transforms.from_euler("x", 0.4, [0.0, 0.0, 2.0]))
    by_position = mapCS(fr["cam"], fr["base"]).tf
    np.testing.assert_array_equal(mapCS(a=fr["cam"], b=fr["base"]).tf, by_position)
    np.testing.assert_array_equal(fr.lookup(target="base", source="cam").tf, by_position)
    np.testing.assert_array_equal(fr.lookup("base", "cam").tf, by_position)


def test_set_q_with_a_mapping_points_to_set_joints():
    model = load_urdf(ARM)
    q = model.q
    with pytest.raises(TypeError, match=r"set_joints\("):
        model.set_q({model.joint_names[0]: 0.5})
    np.testing.assert_array_equal(model.q, q)


def test_joint_is_a_frozen_slotted_dataclass():
    joint = load_urdf(ARM).joints[1]
    assert dataclasses.is_dataclass(joint)
    assert [f.name for f in dataclasses.fields(joint)] == [
        "name", "type", "parent", "child", "origin", "axis", "lower", "upper", "mimic"]
    assert not hasattr(joint, "__dict__")
    for name, value in (("name", "x"), ("lower", 0.0), ("colour", "red")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(joint, name, value)
    for a in (joint.origin, joint.axis):
        assert a.dtype == np.float64 and not a.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0
    moved = dataclasses.replace(joint, name="other")
    assert moved.name == "other" and moved.child == joint.child
    assert not moved.origin.flags.writeable


def test_joint_pickles_and_copies_with_read_only_arrays():
    joint = Joint("j", "revolute", "a", "b", transforms.translation([0.0, 0.0, 1.0]),
                  [0, 0, 1], -1, 2, None)
    assert isinstance(joint.lower, float) and joint.axis.dtype == np.float64
    for back in (pickle.loads(pickle.dumps(joint)), copy.deepcopy(joint), copy.copy(joint)):
        assert (back.name, back.type, back.parent, back.child) == ("j", "revolute", "a", "b")
        np.testing.assert_array_equal(back.origin, joint.origin)
        np.testing.assert_array_equal(back.axis, [0.0, 0.0, 1.0])
        assert (back.lower, back.upper, back.mimic) == (-1.0, 2.0, None)
        assert not back.origin.flags.writeable and not back.axis.flags.writeable
