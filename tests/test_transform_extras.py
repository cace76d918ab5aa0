"""transforms.interpolate, transforms.random and to_ros with a header,
checked against SciPy (docs/design.md, "Transform helpers")."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ninpos import Frames, transforms
from ninpos.io import ros_stamp


def test_interpolate_is_slerp_and_lerp():
    a, b = transforms.random(2, rng=1)
    s = np.linspace(0.0, 1.0, 11)
    m = transforms.interpolate(a, b, s)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))
    np.testing.assert_allclose(m[:, :3, :3], slerp(s).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(m[:, :3, 3], (1 - s)[:, None] * a[:3, 3] + s[:, None] * b[:3, 3],
                               atol=1e-12)
    np.testing.assert_allclose(transforms.interpolate(a, b, 0.0), a, atol=1e-12)
    np.testing.assert_allclose(transforms.interpolate(a, b, 1.0), b, atol=1e-12)


def test_interpolate_takes_the_shorter_path_on_stacks():
    a = transforms.from_euler("z", [10.0, 170.0], degrees=True)
    b = transforms.from_euler("z", [50.0, -170.0], degrees=True)
    mid = transforms.interpolate(a, b, 0.5)
    np.testing.assert_allclose(np.degrees(transforms.as_euler(mid, "xyz")[:, 2]),
                               [30.0, 180.0], atol=1e-9)
    same = transforms.interpolate(a[0], a[0], np.array([0.3, 0.7]))
    np.testing.assert_allclose(same, np.stack([a[0], a[0]]), atol=1e-12)


def test_interpolate_refuses_bad_input():
    a = transforms.random(rng=0)
    with pytest.raises(ValueError):
        transforms.interpolate(a, a * 2, 0.5)
    with pytest.raises(ValueError):
        transforms.interpolate(a, a, np.nan)
    with pytest.raises(ValueError):
        transforms.interpolate(np.stack([a, a]), np.stack([a, a, a]), 0.5)


def test_random_is_rigid_uniform_and_seeded():
    m = transforms.random(20000, rng=3)
    r = m[:, :3, :3]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", r, r), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # uniform over SO(3): the mean of each rotation matrix entry is 0
    assert np.abs(r.mean(axis=0)).max() < 0.03
    np.testing.assert_array_equal(transforms.random(4, rng=7), transforms.random(4, rng=7))
    assert transforms.random(rng=0).shape == (4, 4)
    with pytest.raises(ValueError):
        transforms.random(-1)


def test_to_ros_with_a_header_round_trips_through_set_msg():
    tf = transforms.random(rng=5)
    stamp = ros_stamp(1_700_000_000, 123_456_789)
    msg = transforms.to_ros(tf, parent="odom", child="base_link", stamp=stamp)
    # the float resolves ~0.24 us at epoch times: the nanoseconds nearest the
    # float, which ros_stamp turns back into the same float
    st = msg["header"]["stamp"]
    assert st["sec"] == 1_700_000_000 and abs(st["nanosec"] - 123_456_789) < 250
    assert ros_stamp(st["sec"], st["nanosec"]) == stamp
    assert msg["header"]["frame_id"] == "odom" and msg["child_frame_id"] == "base_link"
    fr = Frames(cache_time=float("inf"))
    fr.set_msg(msg)
    assert fr.parent_of("base_link") == "odom"
    np.testing.assert_allclose(fr["base_link"].tf_at(stamp), tf, atol=1e-12)
    assert set(transforms.to_ros(tf)) == {"translation", "rotation"}
    with pytest.raises(ValueError):
        transforms.to_ros(tf, stamp=np.inf)
    with pytest.raises(TypeError):
        transforms.to_ros(tf, parent=3)
