"""Hostile input: what the library refuses, and what it must still get right
(docs/design.md, "Errors and status codes").

Every refusal is checked three ways: the exception type, a message naming
what was wrong, and an object unchanged afterwards.  The inputs are the ones
an untrusted or careless caller sends: a URDF with a DTD or absurd numbers,
an array where one stamp belongs, stamps of odd dtypes or at the ends of the
double range, a stamped value through a present-time mapping, Ctrl-C during
a very large map, and a copy constructor given the options of a child.
"""

import _thread
import re
import threading
import xml.etree.ElementTree as ET
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from numpy.lib.stride_tricks import as_strided
from scipy.spatial.transform import Rotation, Slerp

import ninpos
from ninpos import (
    WCS,
    Affine3,
    Bridge,
    Coordsys,
    ExtrapolationError,
    Frames,
    Offset3,
    Rigid2,
    Rigid3,
    load_urdf,
    mapCS,
    tf_series,
)

from helpers import random_tf

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"
TRAITS = [Rigid3, Affine3, Offset3, Rigid2]


def urdf(joints="", links=("a", "b"), prolog=""):
    body = "".join(f'<link name="{n}"/>' for n in links)
    return f'{prolog}<robot name="r">{body}{joints}</robot>'


def joint(name="j", jtype="revolute", parent="a", child="b", inner=""):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{inner}</joint>')


def trans(x, tr=Rigid3):
    """A translation by ``x`` along the first axis, in ``tr``'s tf_data_type."""
    if tr is Offset3:
        return np.array([x, 0.0, 0.0])
    m = np.eye(3 if tr is Rigid2 else 4)
    m[0, -1] = x
    return m


def snapshot(*frames):
    """What a rejected call must leave alone: each frame's tf and samples."""
    return [(cs.tf.copy(), *(a.copy() for a in cs.history())) for cs in frames]


def assert_same(before, frames):
    for (tf, stamps, tfs), cs in zip(before, frames, strict=True):
        np.testing.assert_array_equal(cs.tf, tf)
        np.testing.assert_array_equal(cs.history()[0], stamps)
        np.testing.assert_array_equal(cs.history()[1], tfs)


@pytest.fixture
def no_parser(monkeypatch):
    """Any call into the XML parser fails the test: refusals come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("the XML parser was called")
    monkeypatch.setattr(ET, "fromstring", refuse)
    monkeypatch.setattr(ET, "XMLParser", refuse)


# -- URDF: document type declarations ---------------------------------------------------

ATTLIST = '<!DOCTYPE robot [<!ATTLIST origin xyz CDATA "5 6 7">]>'
BARE_ORIGIN = urdf(joint("j", "fixed", inner="<origin/>"))


def test_an_attlist_default_would_move_a_bare_origin():
    # The threat itself, shown with the standard parser: the DTD's default
    # is applied to <origin/>, which then says xyz="5 6 7".
    root = ET.fromstring(ATTLIST + BARE_ORIGIN)
    assert root.find("joint/origin").get("xyz") == "5 6 7"
    # Without the DTD the joint is at the identity.
    m = load_urdf(BARE_ORIGIN)
    np.testing.assert_array_equal(m.joints[0].origin, np.eye(4))


@pytest.mark.usefixtures("no_parser")
@pytest.mark.parametrize("prolog", [
    ATTLIST,
    ATTLIST.lower(),
    '<?xml version="1.0"?>\n<!-- a comment -->\n' + ATTLIST,
    '<!DocType robot>',
    '<!DOCTYPE robot [<!ELEMENT robot ANY>]>',
    '<!DOCTYPE robot SYSTEM "robot.dtd">',
], ids=["attlist", "lower-case", "after-declaration-and-comment", "mixed-case-empty",
        "element-decl", "external"])
def test_any_doctype_is_refused_before_parsing(prolog, tmp_path):
    doc = prolog + BARE_ORIGIN
    with pytest.raises(ValueError, match=r"URDF string: a document type declaration"):
        load_urdf(doc)
    with pytest.raises(ValueError, match=r"URDF string: a document type declaration"):
        load_urdf("\ufeff" + doc)
    for data in (doc.encode(), doc.encode("utf-16"), b"\xef\xbb\xbf" + doc.encode()):
        path = tmp_path / "dtd.urdf"
        path.write_bytes(data)
        with pytest.raises(ValueError, match=re.escape(str(path)) + ": a document type"):
            load_urdf(path)


@pytest.mark.usefixtures("no_parser")
def test_entities_are_still_refused():
    with pytest.raises(ValueError, match="entity declarations are refused"):
        load_urdf(urdf(prolog='<!DOCTYPE robot [<!ENTITY x "y">]>'))


# -- URDF: axes --------------------------------------------------------------------------

def rotation_part_is_rigid(poses):
    for m in poses.reshape(-1, 4, 4):
        r = m[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(m[3], [0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("xyz, unit", [
    ("1e200 0 0", [1.0, 0.0, 0.0]),              # its square overflows
    ("-1e308 0 0", [-1.0, 0.0, 0.0]),
    ("0 1e200 1e200", [0.0, 2 ** -0.5, 2 ** -0.5]),
    ("1e-320 0 0", [1.0, 0.0, 0.0]),             # subnormal: its square underflows
    ("0 0 3e-200", [0.0, 0.0, 1.0]),
], ids=["1e200", "-1e308", "two-big", "subnormal", "tiny"])
def test_extreme_axes_normalise_to_a_unit_axis(xyz, unit):
    m = load_urdf(urdf(joint(inner=f'<axis xyz="{xyz}"/>')))
    axis = m.joints[0].axis
    np.testing.assert_allclose(axis, unit, rtol=0, atol=1e-15)
    assert np.linalg.norm(axis) == pytest.approx(1.0, abs=1e-15)
    q = 0.7
    m.set_q([q])
    ref = Rotation.from_rotvec(np.array(unit) * q).as_matrix()
    np.testing.assert_allclose(m.poses()[1][:3, :3], ref, atol=1e-12)
    rotation_part_is_rigid(m.poses())
    rotation_part_is_rigid(m.poses(np.linspace(-3, 3, 7)[:, None]))


def test_prismatic_extreme_axis_moves_by_the_value():
    m = load_urdf(urdf(joint(jtype="prismatic", inner='<axis xyz="0 1e300 0"/>')))
    m.set_q([0.25])
    np.testing.assert_array_equal(m.poses()[1][:3, 3], [0.0, 0.25, 0.0])


@pytest.mark.parametrize("xyz", ["inf 0 0", "1e400 0 0", "0 nan 0", "-inf 1 1"])
def test_non_finite_axes_are_refused(xyz):
    with pytest.raises(ValueError, match=r"joint 'j': <axis xyz=.*> must be 3 finite numbers"):
        load_urdf(urdf(joint(inner=f'<axis xyz="{xyz}"/>')))


@pytest.mark.parametrize("jtype", ["revolute", "continuous", "prismatic"])
def test_zero_axis_of_a_moving_joint_is_refused(jtype):
    with pytest.raises(ValueError, match=r"joint 'j': <axis xyz> is zero"):
        load_urdf(urdf(joint(jtype=jtype, inner='<axis xyz="0 0 0"/>')))


def test_zero_axis_of_a_fixed_joint_is_kept():
    m = load_urdf(urdf(joint(jtype="fixed", inner='<axis xyz="0 -0 0"/>')))
    np.testing.assert_array_equal(m.joints[0].axis, [0.0, 0.0, 0.0])
    assert m.nq == 0


# -- URDF: limits and mimics -------------------------------------------------------------

@pytest.mark.parametrize("jtype", ["revolute", "prismatic"])
def test_lower_above_upper_is_refused(jtype):
    doc = urdf(joint("elbow", jtype, inner='<limit lower="1.5" upper="-1.5"/>'))
    with pytest.raises(ValueError, match=r"joint 'elbow': <limit lower='1.5' upper='-1.5'> "
                                         r"has lower > upper"):
        load_urdf(doc)


def test_equal_limits_and_one_sided_limits_load():
    m = load_urdf(urdf(joint(inner='<limit lower="0.5" upper="0.5"/>')))
    assert (m.lower[0], m.upper[0]) == (0.5, 0.5)
    m = load_urdf(urdf(joint(inner='<limit lower="2"/>')))
    assert (m.lower[0], m.upper[0]) == (2.0, np.inf)


@pytest.mark.parametrize("attr", ["multiplier", "offset"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999"])
def test_non_finite_mimic_multiplier_or_offset_is_refused(attr, value):
    doc = urdf(joint("j1") + joint("j2", parent="b", child="c",
                                   inner=f'<mimic joint="j1" {attr}="{value}"/>'),
               links=("a", "b", "c"))
    with pytest.raises(ValueError, match=rf"joint 'j2': <mimic {attr}='{value}'> must be 1 "
                                         rf"finite number"):
        load_urdf(doc)


# -- URDF: sources -----------------------------------------------------------------------

@pytest.mark.parametrize("src", ["", " ", "\n\t \r\n", "\ufeff", " \ufeff \n"])
def test_empty_string_is_an_empty_urdf_not_a_path(src):
    with pytest.raises(ValueError, match="empty URDF"):
        load_urdf(src)


@pytest.mark.parametrize("data", [b"", b"  \n\t", b"\xef\xbb\xbf", "\n".encode("utf-16")],
                         ids=["empty", "blank", "bom-only", "utf16-blank"])
def test_empty_file_is_an_empty_urdf(tmp_path, data):
    path = tmp_path / "empty.urdf"
    path.write_bytes(data)
    for src in (path, str(path)):
        with pytest.raises(ValueError, match=re.escape(str(path)) + ": empty URDF"):
            load_urdf(src)


def test_missing_file_is_still_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_urdf(tmp_path / "missing.urdf")


@pytest.mark.parametrize("lead", ["\ufeff", "\n  \ufeff", "\ufeff\n\n  ", " \ufeff "])
def test_string_with_a_byte_order_mark_is_xml(lead):
    text = ARM.read_text()
    m = load_urdf(lead + text)
    ref = load_urdf(ARM)
    assert m.names == ref.names and m.joint_names == ref.joint_names
    np.testing.assert_array_equal(m.poses(), ref.poses())


# -- one stamp where one is expected -----------------------------------------------------

ARRAYS = [[1.0], (1.0,), [1.0, 2.0], np.array([1.0]), np.array([[1.0]]), np.array([1.0, 2.0]),
          np.zeros(0)]
ARRAY_IDS = ["list1", "tuple1", "list2", "ndarray1", "ndarray11", "ndarray2", "empty"]


def stamped_frame():
    a = Coordsys(WCS, trans(0.0), name="a")
    a.set_tf(trans(0.0), stamp=0.0)
    a.set_tf(trans(2.0), stamp=2.0)
    return a


@pytest.mark.parametrize("stamp", ARRAYS, ids=ARRAY_IDS)
def test_an_array_where_one_stamp_is_expected_is_refused(stamp):
    a = stamped_frame()
    before = snapshot(a)
    msg = r"stamp: one stamp was expected, an array was given \((list|tuple|ndarray) "
    calls = [lambda: a.set_tf(trans(1.0), stamp=stamp), lambda: a.tf_at(stamp),
             lambda: mapCS(a, WCS, stamp=stamp), lambda: a.point(stamp=stamp),
             lambda: a.cloud(np.zeros((1, 3)), stamp=stamp)]
    for call in calls:
        with pytest.raises(TypeError, match=msg):
            call()
    assert_same(before, [a])
    fr = Frames()
    fr.set("a", "world", trans(0.0), stamp=0.0)
    fr.set("a", "world", trans(2.0), stamp=2.0)
    before = snapshot(fr["a"])
    with pytest.raises(TypeError, match=msg):
        fr.set("a", "world", trans(1.0), stamp=stamp)
    with pytest.raises(TypeError, match=msg):
        fr.lookup("world", "a", stamp=stamp)
    with pytest.raises(TypeError, match=msg):
        fr.can_lookup("world", "a", stamp=stamp)
    assert_same(before, [fr["a"]])
    arm = load_urdf(ARM)
    with pytest.raises(TypeError, match=msg):
        arm.set_q(np.zeros(arm.nq), stamp=stamp)
    assert all(len(arm[n].history()[0]) == 0 for n in arm.names)


@pytest.mark.parametrize("stamp", [1, np.float64(1.0), np.float32(1.0), np.int64(1),
                                   np.uint8(1), np.array(1.0), np.array(1, dtype=np.int32)],
                         ids=["int", "f8", "f4", "i8", "u1", "0d-f8", "0d-i4"])
def test_scalars_and_zero_d_arrays_of_real_dtype_are_one_stamp(stamp):
    a = stamped_frame()
    np.testing.assert_array_equal(a.tf_at(stamp), trans(1.0))
    np.testing.assert_array_equal(mapCS(a, WCS, stamp=stamp).tf, trans(1.0))
    assert mapCS(a, WCS, stamp=stamp).stamp == 1.0
    assert a.set_tf(trans(1.5), stamp=stamp)
    np.testing.assert_array_equal(a.history()[0], [0.0, 1.0, 2.0])


@pytest.mark.parametrize("stamp", [np.float16(1.0), np.longdouble(1.0), np.complex128(1.0),
                                   np.bool_(True), np.array(1.0, dtype=object),
                                   np.datetime64(1, "s"), np.array(1.0, dtype=np.float16),
                                   np.ma.masked_array(1.0), np.ma.masked],
                         ids=["f2", "longdouble", "c16", "bool", "0d-object", "datetime64",
                              "0d-f2", "masked", "masked-constant"])
def test_one_stamp_of_a_refused_dtype(stamp):
    a = stamped_frame()
    before = snapshot(a)
    for call in (lambda: a.set_tf(trans(1.0), stamp=stamp), lambda: a.tf_at(stamp),
                 lambda: mapCS(a, WCS, stamp=stamp)):
        with pytest.raises(TypeError, match=r"stamp must be a real number of seconds"):
            call()
    assert_same(before, [a])


# -- arrays of stamps --------------------------------------------------------------------

@pytest.mark.parametrize("stamps, dtype", [
    (np.array([0.5, 1.0], dtype=np.float16), "float16"),
    (np.array([0.5, 1.0], dtype=np.longdouble), "float128|longdouble"),
    (np.array([0.5, 1.0], dtype=np.complex128), "complex128"),
    (np.array([0.5, 1.0], dtype=object), "object"),
    (np.array([True, False]), "bool"),
    (np.array(["0.5", "1.0"]), "<U3"),
    (["0.5"], "<U3"),
    ([0.5j], "complex128"),
    (np.array([1, 2], dtype="datetime64[s]"), r"datetime64\[s\]"),
    (np.array([1, 2], dtype="timedelta64[s]"), r"timedelta64\[s\]"),
], ids=["f2", "longdouble", "c16", "object", "bool", "str", "str-list", "complex-list",
        "datetime64", "timedelta64"])
def test_stamp_arrays_refuse_the_dtypes_transforms_refuse(stamps, dtype):
    a = stamped_frame()
    before = snapshot(a)
    out = np.full((len(stamps), 4, 4), 7.0)
    with pytest.raises(TypeError, match=rf"stamps must be a real numeric array, got dtype "
                                        rf"({dtype}) \(integer, float32 or float64"):
        tf_series(a, WCS, stamps, out=out)
    np.testing.assert_array_equal(out, 7.0)
    assert_same(before, [a])
    # The same dtypes as transforms: refused there too, with TypeError.
    if np.asarray(stamps).dtype.kind not in "MmU":
        with pytest.raises(TypeError):
            a.tf = np.eye(4).astype(np.asarray(stamps).dtype)


def test_masked_stamp_arrays_are_refused():
    a = stamped_frame()
    stamps = np.ma.masked_array([0.5, 99.0], mask=[False, True])
    out = np.full((2, 4, 4), 7.0)
    with pytest.raises(TypeError, match="stamps must be a plain array, got a masked array"):
        tf_series(a, WCS, stamps, out=out)
    np.testing.assert_array_equal(out, 7.0)
    np.testing.assert_array_equal(tf_series(a, WCS, stamps.compressed()), [trans(0.5)])


@pytest.mark.parametrize("dtype", [np.int32, np.uint16, np.float32, np.float64])
def test_stamp_arrays_of_real_dtypes_are_used_as_float64(dtype):
    a = stamped_frame()
    stamps = np.array([0, 1, 2], dtype=dtype)
    np.testing.assert_array_equal(tf_series(a, WCS, stamps),
                                  [trans(0.0), trans(1.0), trans(2.0)])


# -- interpolation at the ends of the double range ---------------------------------------

BIG = 1.5e308


def extreme_frame(tr, tf0, tf1, t0=-BIG, t1=BIG):
    a = Coordsys(WCS, tf0, traits=tr, name="far")
    a.cache_time = float("inf")
    a.set_tf(tf0, stamp=t0)
    a.set_tf(tf1, stamp=t1)
    return a


@pytest.mark.parametrize("tr", TRAITS, ids=lambda t: t.name)
def test_midpoint_of_stamps_at_the_ends_of_the_double_range(tr):
    rng = np.random.default_rng(17)
    tf0, tf1 = random_tf(tr, rng), random_tf(tr, rng)
    far = extreme_frame(tr, tf0, tf1)
    near = extreme_frame(tr, tf0, tf1, -1.0, 1.0)
    # u = 1/2 exactly at 0, as between -1 and 1: the same bits.
    for got in (far.tf_at(0.0), mapCS(far, WCS, stamp=0.0).tf, tf_series(far, WCS, [0.0])[0]):
        assert np.isfinite(got).all()
        np.testing.assert_array_equal(got, near.tf_at(0.0))
    if tr is Rigid3:    # and that is SciPy's slerp halfway
        mid = Slerp([0.0, 1.0], Rotation.from_matrix([tf0[:3, :3], tf1[:3, :3]]))(0.5)
        np.testing.assert_allclose(far.tf_at(0.0)[:3, :3], mid.as_matrix(), atol=1e-12)
        np.testing.assert_allclose(far.tf_at(0.0)[:3, 3], (tf0[:3, 3] + tf1[:3, 3]) / 2,
                                   atol=1e-12)


@pytest.mark.parametrize("t", [-1.4e308, -1e300, -5e-324, 1.0, 1e307, 1.49e308])
def test_fraction_at_the_ends_of_the_double_range_is_the_exact_one(t):
    # Offset3: the translation is a + u (b - a); u is checked against the
    # exact fraction rounded once (the plain formula overflows here).
    far = extreme_frame(Offset3, np.zeros(3), np.array([1.0, 0.0, 0.0]))
    u = float((Fraction(t) - Fraction(-BIG)) / (Fraction(BIG) - Fraction(-BIG)))
    got = far.tf_at(t)[0]
    assert np.isfinite(got)
    assert got == pytest.approx(u, rel=1e-15, abs=0)


def test_ordinary_stamps_keep_the_bits_of_the_plain_fraction():
    rng = np.random.default_rng(5)
    stamps = np.sort(rng.uniform(-1e3, 1e3, 40))
    x = rng.normal(size=40)
    a = Coordsys(WCS, np.zeros(3), traits=Offset3)
    a.cache_time = float("inf")
    for s, v in zip(stamps, x, strict=True):
        a.set_tf([v, 0.0, 0.0], stamp=s)
    ts = rng.uniform(stamps[0], stamps[-1], 200)
    got = tf_series(a, WCS, ts)[:, 0]
    k = np.searchsorted(stamps, ts, side="right") - 1
    k = np.minimum(k, len(stamps) - 2)
    u = (ts - stamps[k]) / (stamps[k + 1] - stamps[k])
    np.testing.assert_array_equal(got, x[k] + u * (x[k + 1] - x[k]))


# -- a stamped value through a present-time mapping --------------------------------------

def tree_with_history():
    """root (samples) -> a (static) -> leaf (static); root -> b (samples);
    root -> c (static)."""
    root = Coordsys(WCS, trans(0.0), name="root")
    a = Coordsys(root, trans(1.0), name="a")
    leaf = Coordsys(a, trans(10.0), name="leaf")
    b = Coordsys(root, trans(100.0), name="b")
    c = Coordsys(root, trans(-5.0), name="c")
    for t in (0.0, 1.0, 2.0):
        root.set_tf(trans(t), stamp=t)
        b.set_tf(trans(100.0 + t), stamp=t)
    return root, a, leaf, b, c


def present_mappings(src, dst):
    return {"Bridge": Bridge(src, dst), "mapCS": mapCS(src, dst),
            "snapshot": Bridge(src, dst).snapshot()}


@pytest.mark.parametrize("kind", ["Bridge", "mapCS", "snapshot"])
def test_static_path_maps_a_stamped_value_and_keeps_its_stamp(kind):
    root, a, leaf, b, c = tree_with_history()
    t = present_mappings(leaf, a)[kind]
    p = leaf.point([1.0, 2.0, 3.0], stamp=1.5)
    q = t(p)
    assert q.stamp == 1.5 and q.cs == a
    np.testing.assert_array_equal(q.q, [11.0, 2.0, 3.0])
    np.testing.assert_array_equal(q.q, p.to(a).q)
    cl = leaf.cloud(np.ones((4, 3)), stamp=0.25)
    mc = t(cl)
    assert mc.stamp == 0.25
    np.testing.assert_array_equal(mc.array, cl.to(a).array)
    # Both ends under a moving common ancestor: the ancestor is not on the path.
    t = present_mappings(leaf, c)[kind]
    q = t(p)
    assert q.stamp == 1.5 and q.cs == c
    np.testing.assert_array_equal(q.q, [17.0, 2.0, 3.0])


@pytest.mark.parametrize("kind", ["Bridge", "mapCS", "snapshot"])
@pytest.mark.parametrize("ends", ["source-side", "destination-side", "both"])
def test_path_with_history_refuses_a_stamped_value(kind, ends):
    root, a, leaf, b, c = tree_with_history()
    src, dst = {"source-side": (leaf, WCS), "destination-side": (WCS, leaf),
                "both": (leaf, b)}[ends]
    t = present_mappings(src, dst)[kind]
    held = {"source-side": "'root'", "destination-side": "'root'", "both": "'b'"}[ends]
    frames = [root, a, leaf, b, c]
    before = snapshot(*frames)
    p = src.point([1.0, 0.0, 0.0], stamp=1.5)
    with pytest.raises(ValueError) as err:
        t(p)
    msg = str(err.value)
    assert "stamped 1.5" in msg and f"frame {held}" in msg
    assert "value.to(dst)" in msg and "mapCS(src, dst, stamp=value.stamp)" in msg
    arr = np.ones((3, 3))
    cl = src.cloud(arr.copy(), stamp=1.5)
    out = np.full((3, 3), 7.0)
    with pytest.raises(ValueError, match=re.escape("cloud.to(dst) or mapCS(src, dst, "
                                                   "stamp=cloud.stamp)")):
        t(cl, out=out)
    np.testing.assert_array_equal(out, 7.0)
    np.testing.assert_array_equal(cl.array, arr)
    assert p.stamp == 1.5 and cl.stamp == 1.5
    assert_same(before, frames)
    # The two ways out map at the value's time.
    q = p.to(dst)
    assert q.stamp == 1.5
    np.testing.assert_array_equal(q.q, mapCS(src, dst, stamp=p.stamp)(p).q)
    # An unstamped value maps at the present as always.
    assert t(src.point([1.0, 0.0, 0.0])).stamp is None


def test_history_above_a_lock_still_counts():
    root, a, leaf, b, c = tree_with_history()
    with a:
        assert a.locked
        with pytest.raises(ValueError, match="frame 'root'"):
            Bridge(leaf, WCS)(leaf.point(stamp=1.0))


def test_unnamed_frame_with_history_is_labelled():
    a = Coordsys(WCS, trans(0.0))
    a.set_tf(trans(1.0), stamp=1.0)
    with pytest.raises(ValueError, match="frame <unnamed>"):
        mapCS(a, WCS)(a.point(stamp=1.0))
    a.clear_history()      # no samples left: a static path again
    assert mapCS(a, WCS)(a.point(stamp=1.0)).stamp == 1.0


# -- Ctrl-C during the map of a very large cloud -----------------------------------------

@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_ctrl_c_interrupts_a_large_cloud_map(dtype, sigint):
    # 4e9 points viewed on one point (stride 0, in and out): no memory, and
    # far more work than the 0.2 s before the interrupt (seconds without it).
    rng = np.random.default_rng(3)
    a = Coordsys(WCS, random_tf(Rigid3, rng), name="a")
    b = Coordsys(a, random_tf(Rigid3, rng), name="b")
    before = snapshot(a, b)
    n = 4 * 10**9
    src = as_strided(np.ones(3, dtype=dtype), shape=(n, 3), strides=(0, np.dtype(dtype).itemsize),
                     writeable=False)
    buf = np.zeros(3, dtype=dtype)
    out = as_strided(buf, shape=(n, 3), strides=(0, buf.itemsize), writeable=True)
    cloud = b.cloud(src)
    timer = threading.Timer(0.2, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as err:
            cloud.to(WCS, out=out)
    finally:
        timer.cancel()
        timer.join()
    # Raised inside the map (between two chunks), not after it returned.
    frames = [Path(str(entry.path)).name for entry in err.traceback]
    assert "_cloud.pyx" in frames, frames
    assert_same(before, [a, b])
    # What was written before the interrupt is the map of the point.
    np.testing.assert_array_equal(buf, mapCS(b, WCS)(np.ones((1, 3), dtype=dtype))[0])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("layout", ["C", "strided", "negative", "F"])
def test_chunked_maps_give_the_bits_of_row_by_row_maps(dtype, layout):
    # More rows than one chunk (2**20), not a multiple of it; each row
    # compared with its map in a cloud of five (one kernel call).
    rng = np.random.default_rng(8)
    n = 2**20 + 12345
    full = rng.normal(scale=50.0, size=(n, 4)).astype(dtype)
    pts = {"C": np.ascontiguousarray(full[:, :3]), "strided": full[:, :3],
           "negative": full[::-1, 1:], "F": np.asfortranarray(full[:, :3])}[layout]
    t = mapCS(Coordsys(WCS, random_tf(Rigid3, rng)), WCS)
    got = t(pts)
    in_place = pts.copy(order="K")
    t(in_place, out=in_place)
    np.testing.assert_array_equal(in_place, got)
    for lo in (0, 2**20 - 3, 2**20, n - 5):
        np.testing.assert_array_equal(got[lo:lo + 5], t(np.ascontiguousarray(pts[lo:lo + 5])))


# -- the "latest" look-up reads no field of an empty hop first ---------------------------

def test_latest_disjoint_histories_named_with_an_empty_hop_first():
    upper = Coordsys(WCS, trans(0.0), name="upper")
    for t in (5.0, 6.0):
        upper.set_tf(trans(t), stamp=t)
    mid = Coordsys(upper, trans(0.0), name="mid")
    for t in (0.0, 1.0):
        mid.set_tf(trans(t), stamp=t)
    low = Coordsys(mid, trans(3.0), name="low")      # static: the first hop is empty
    out_of = snapshot(upper, mid, low)
    with pytest.raises(ExtrapolationError, match=r"frame 'mid' ends at 1\.0, before frame "
                                                 r"'upper' starts at 5\.0"):
        mapCS(low, WCS, stamp="latest")
    with pytest.raises(ExtrapolationError, match=r"frame 'mid' ends at 1\.0, before frame "
                                                 r"'upper' starts at 5\.0"):
        mapCS(WCS, low, stamp="latest")
    assert_same(out_of, [upper, mid, low])


# -- the copy constructor given the options of a child -----------------------------------

COPY_MESSAGE = ("Coordsys(other, name=..., traits=...) without tf would copy other; make a "
                "child with Coordsys(parent, tf, name=...), or a copy with Coordsys(other)")


def others(tr):
    """A WCS handle and a node of traits ``tr``."""
    return {"wcs-handle": Coordsys(traits=tr),
            "node": Coordsys(WCS, random_tf(tr, 1), traits=tr, name="other")}


@pytest.mark.parametrize("given", TRAITS, ids=lambda t: f"traits={t.name}")
@pytest.mark.parametrize("own", TRAITS, ids=lambda t: f"of-{t.name}")
@pytest.mark.parametrize("which", ["wcs-handle", "node"])
def test_copy_constructor_with_traits_names_the_two_ways_out(own, given, which):
    other = others(own)[which]
    tf, name, parent = other.tf.copy(), other.name, other.parent
    for kw in ({"traits": given}, {"traits": given, "name": "x"}):
        with pytest.raises(TypeError) as err:
            Coordsys(other, **kw)
        assert str(err.value) == COPY_MESSAGE
    np.testing.assert_array_equal(other.tf, tf)
    assert other.name == name and other.parent == parent and other.traits is own
    assert other.is_wcs == (which == "wcs-handle")


@pytest.mark.parametrize("own", TRAITS, ids=lambda t: t.name)
@pytest.mark.parametrize("which", ["wcs-handle", "node"])
def test_copy_constructor_with_a_name_names_the_two_ways_out(own, which):
    other = others(own)[which]
    with pytest.raises(TypeError) as err:
        Coordsys(other, name="x")
    assert str(err.value) == COPY_MESSAGE
    assert other.name == (None if which == "wcs-handle" else "other")
    # The ways out: a copy, and a child (with matching traits) or a new root.
    assert Coordsys(other).traits is own
    child = Coordsys(other, random_tf(own, 2), name="x", traits=own)
    assert child.parent == other and child.name == "x"


def test_the_world_sentinel_still_takes_traits():
    for tr in TRAITS:
        w = Coordsys(WCS, traits=tr)
        assert w.is_wcs and w.traits is tr
    with pytest.raises(ValueError, match="no backend to hold a name"):
        Coordsys(WCS, name="x")


def test_child_with_mismatched_traits_still_says_so():
    root = Coordsys(WCS, random_tf(Rigid2, 0), traits=Rigid2)
    with pytest.raises(TypeError, match="does not match the parent's traits"):
        Coordsys(root, random_tf(Rigid3, 0), traits=Rigid3)
