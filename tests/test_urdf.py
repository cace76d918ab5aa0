"""Robot models from URDF (docs/design.md, "Named frames and robot models").

Link poses are checked against an independent forward kinematics written here
with SciPy rotations (``origin @ motion(q)`` per joint, composed root first);
the cross-checks against Pinocchio and pytransform3d on real robots are in
``test_urdf_crosscheck.py``.  The bad-URDF matrix checks each refusal names
the element, and the untrusted-input tests that a DTD is refused before the
XML parser is even called (more in ``test_hostile_input.py``).
"""

import copy
import pickle
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ninpos
from ninpos import WCS, Coordsys, Frames, Joint, Model, load_urdf

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"


def motion(joint, value):
    """origin @ motion(value), with SciPy: the reference for one joint."""
    m = np.eye(4)
    if joint.type in ("revolute", "continuous"):
        m[:3, :3] = Rotation.from_rotvec(np.asarray(joint.axis) * value).as_matrix()
    elif joint.type == "prismatic":
        m[:3, 3] = np.asarray(joint.axis) * value
    return joint.origin @ m


def reference_poses(model, q, base=None):
    """World pose of every link for ``q``: fixed and free joints at their origin."""
    base = np.eye(4) if base is None else base
    vals = dict(zip(model.joint_names, q, strict=True))
    world = {model.root: base}
    pending = list(model.joints)
    while pending:
        for j in list(pending):
            if j.parent in world:
                v = 0.0
                if j.type in ("revolute", "continuous", "prismatic"):
                    v = j.mimic[1] * vals[j.mimic[0]] + j.mimic[2] if j.mimic else vals[j.name]
                world[j.child] = world[j.parent] @ motion(j, v)
                pending.remove(j)
    return world


def urdf(joints="", links=("a", "b"), name="r", extra=""):
    body = "".join(f'<link name="{n}"/>' for n in links)
    return f'<robot name="{name}">{body}{joints}{extra}</robot>'


def joint(name="j", jtype="revolute", parent="a", child="b", inner=""):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{inner}</joint>')


@pytest.fixture
def arm():
    return load_urdf(ARM)


def test_arm_structure(arm):
    assert isinstance(arm, Model) and isinstance(arm, Frames)
    assert arm.name == "arm" and arm.root == "base"
    assert arm.names[0] == "base" and len(arm) == 9
    assert "world" not in arm
    assert arm.joint_names == ("pan", "shoulder", "elbow", "wrist_roll", "grip") and arm.nq == 5
    assert [j.name for j in arm.joints][:3] == ["pan", "shoulder", "elbow"]
    grip_m = arm.joints[5]
    assert isinstance(grip_m, Joint) and grip_m.mimic == ("grip", -1.0, 0.0)
    assert grip_m.type == "prismatic" and grip_m.parent == "wrist"
    assert grip_m.child == "finger_right"
    wrist = arm.joints[3]
    assert wrist.lower == -np.inf and wrist.upper == np.inf
    np.testing.assert_array_equal(arm.lower, [-3.14, -1.57, -2.5, -np.inf, 0.0])
    np.testing.assert_array_equal(arm.upper, [3.14, 1.57, 2.5, np.inf, 0.04])
    with pytest.raises(ValueError):
        arm.joints[0].origin[0, 0] = 2.0          # read-only
    np.testing.assert_array_equal(arm.q, np.zeros(5))
    assert arm.parent_of("turntable") == "base" and arm.parent_of("base") is None
    assert arm["base"].parent == WCS


def test_set_q_poses_against_reference(arm):
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = arm.random_q(rng)
        assert np.all(q >= np.where(np.isfinite(arm.lower), arm.lower, -np.pi))
        assert np.all(q <= np.where(np.isfinite(arm.upper), arm.upper, np.pi))
        arm.set_q(q)
        np.testing.assert_array_equal(arm.q, q)
        ref = reference_poses(arm, q)
        p = arm.poses()
        for k, name in enumerate(arm.names):
            np.testing.assert_allclose(p[k], ref[name], atol=1e-12)
            np.testing.assert_allclose(arm[name].tf_to_WCS(), ref[name], atol=1e-12)
    # the mimic finger mirrors the driven one
    arm.set_joint("grip", 0.03)
    np.testing.assert_allclose(arm["finger_right"].tf[:3, 3], [0.0, -0.04, 0.05], atol=1e-15)
    np.testing.assert_allclose(arm["finger_left"].tf[:3, 3], [0.0, 0.04, 0.05], atol=1e-15)


def test_rejected_set_q_changes_nothing(arm):
    arm.set_q([0.1, 0.2, 0.3, 0.4, 0.01])
    before = arm.poses().copy()
    for bad, error in ([([0.0] * 4, ValueError), ([0.0] * 6, ValueError),
                        ([np.nan, 0, 0, 0, 0], ValueError), ([0, 0, np.inf, 0, 0], ValueError),
                        ("abcde", TypeError), ([[0.0] * 5], ValueError), (None, TypeError)]):
        with pytest.raises(error):
            arm.set_q(bad)
        np.testing.assert_array_equal(arm.poses(), before)
        np.testing.assert_array_equal(arm.q, [0.1, 0.2, 0.3, 0.4, 0.01])
    with pytest.raises(KeyError):
        arm.set_joint("nope", 1.0)
    with pytest.raises(ValueError, match="mimic"):
        arm.set_joint("grip_mirror", 0.01)
    with pytest.raises(ValueError, match="fixed"):
        arm.set_joint("tool_mount", 0.01)
    with pytest.raises(ValueError, match="finite"):
        arm.set_joint("pan", np.nan)
    with pytest.raises(ValueError):
        arm.set_joints({"pan": 1.0, "grip_mirror": 0.0})     # checked before any is set
    with pytest.raises(KeyError):
        arm.set_joints({"pan": 1.0, "nope": 0.0})
    np.testing.assert_array_equal(arm.q, [0.1, 0.2, 0.3, 0.4, 0.01])
    np.testing.assert_array_equal(arm.poses(), before)
    arm.set_joints({"pan": 1.0, "elbow": -1.0})
    np.testing.assert_array_equal(arm.q, [1.0, 0.2, -1.0, 0.4, 0.01])


def test_links_set_by_hand_hold_until_set_q_moves_them(arm):
    marker = arm["marker"]
    np.testing.assert_array_equal(marker.tf[:3, 3], [1.0, 0.0, 0.0])
    moved = np.eye(4)
    moved[:3, 3] = [0.0, 2.0, 3.0]
    marker.tf = moved
    arm.set_q(arm.random_q(1))
    np.testing.assert_array_equal(marker.tf, moved)
    # a link's tf set by hand holds until the next set_q
    arm["upper_arm"].tf = moved
    np.testing.assert_array_equal(arm["upper_arm"].tf, moved)
    arm.set_q(arm.q)
    assert not np.array_equal(arm["upper_arm"].tf, moved)


def test_poses_of_q_do_not_change_the_model_and_ignore_locks(arm):
    rng = np.random.default_rng(2)
    arm.set_q(arm.random_q(rng))
    q_now, before = arm.q, arm.poses().copy()
    q = arm.random_q(rng)
    p = arm.poses(q)
    ref = reference_poses(arm, q)
    for k, name in enumerate(arm.names):
        np.testing.assert_allclose(p[k], ref[name], atol=1e-12)
    np.testing.assert_array_equal(arm.q, q_now)
    np.testing.assert_array_equal(arm.poses(), before)
    # locks: Frames.poses() uses them, poses(q) does not
    arm["forearm"].lock()
    arm.set_q(q)
    locked = arm.poses()
    k = arm.names.index("tool")
    np.testing.assert_allclose(locked[k], arm["tool"].tf_to_WCS(), atol=1e-12)
    assert not np.allclose(locked[k], ref["tool"])
    np.testing.assert_allclose(arm.poses(q)[k], ref["tool"], atol=1e-12)
    arm["forearm"].unlock()
    np.testing.assert_allclose(arm.poses()[k], ref["tool"], atol=1e-12)


def test_batched_poses(arm):
    rng = np.random.default_rng(3)
    Q = np.stack([arm.random_q(rng) for _ in range(7)])
    P = arm.poses(Q)
    assert P.shape == (7, 9, 4, 4)
    for b in range(7):
        np.testing.assert_array_equal(P[b], arm.poses(Q[b]))
    sel = ["tool", "base"]
    np.testing.assert_array_equal(arm.poses(Q, names=sel), P[:, [7, 0]])
    out = np.empty((7, 9, 4, 4))
    assert arm.poses(Q, out=out) is out
    np.testing.assert_array_equal(out, P)
    out2 = np.empty((7, 2, 4, 4))
    assert arm.poses(Q, names=sel, out=out2) is out2
    np.testing.assert_array_equal(out2, P[:, [7, 0]])
    with pytest.raises(ValueError, match="out"):
        arm.poses(Q, out=np.empty((7, 9, 4, 4), np.float32))
    with pytest.raises(ValueError, match="shape"):
        arm.poses(np.zeros((7, 4)))
    with pytest.raises(ValueError, match="finite"):
        arm.poses(np.full((2, 5), np.nan))
    with pytest.raises(TypeError):
        arm.poses(Q[0], ["tool"])            # names is keyword-only
    assert arm.poses(np.zeros((0, 5))).shape == (0, 9, 4, 4)


def test_model_under_a_parent_and_world_link():
    rng = np.random.default_rng(4)
    base = Coordsys(WCS, np.eye(4))
    base.tf = ninpos.transforms.from_rotvec(rng.normal(size=3), rng.normal(size=3))
    doc = urdf(joint("j", "revolute", "world", "b", '<axis xyz="0 1 0"/>'), links=("world", "b"))
    m = load_urdf(doc, parent=base)
    assert m.root == "world" and m.names == ["world", "b"]
    assert m["world"].parent == base and not m["world"].is_wcs
    m.set_q([0.5])
    ref = reference_poses(m, [0.5], base.tf_to_WCS())
    np.testing.assert_allclose(m.poses()[1], ref["b"], atol=1e-12)
    np.testing.assert_allclose(m.poses([0.5])[1], ref["b"], atol=1e-12)
    with pytest.raises(TypeError):
        load_urdf(doc, parent=Coordsys(WCS, np.eye(3), traits=ninpos.Rigid2))
    with pytest.raises(TypeError):
        load_urdf(doc, parent="world")


def test_sources_path_string_and_whitespace(tmp_path):
    text = ARM.read_text()
    for src in (ARM, str(ARM), text, "\n\n   \t" + text):
        m = load_urdf(src)
        assert m.names[0] == "base" and m.nq == 5
    with pytest.raises(FileNotFoundError):
        load_urdf(str(tmp_path / "missing.urdf"))
    with pytest.raises(TypeError):
        load_urdf(b"<robot/>")
    # an encoding declaration and a BOM are honoured
    p = tmp_path / "utf16.urdf"
    p.write_bytes(text.replace('<?xml version="1.0"?>',
                               '<?xml version="1.0" encoding="UTF-16"?>').encode("utf-16"))
    assert load_urdf(p).names == load_urdf(ARM).names


def test_frames_added_to_a_model_and_pickling(arm):
    arm.add("camera", "tool", ninpos.transforms.translation([0.0, 0.0, 0.05]))
    q = arm.random_q(5)
    arm.set_q(q)
    k = arm.names.index("camera")
    ref = reference_poses(arm, q)["tool"] @ ninpos.transforms.translation([0, 0, 0.05])
    np.testing.assert_allclose(arm.poses()[k], ref, atol=1e-12)
    np.testing.assert_allclose(arm.poses(q)[k], ref, atol=1e-12)
    with pytest.raises(ValueError, match="link"):
        arm.remove("tool")
    for m in (pickle.loads(pickle.dumps(arm)), copy.deepcopy(arm)):
        assert isinstance(m, Model) and m.names == arm.names
        np.testing.assert_array_equal(m.q, q)
        np.testing.assert_array_equal(m.poses(), arm.poses())
        q2 = m.random_q(6)
        m.set_q(q2)
        np.testing.assert_allclose(m.poses(), m.poses(q2), atol=1e-12)
        np.testing.assert_array_equal(arm.q, q)      # independent
    arm.remove("camera")


BAD = [
    ("<robot><link name='a'>", "malformed XML"),
    ("<notrobot/>", "not <robot>"),
    (urdf(links=("a", "a")), "duplicate link name 'a'"),
    (urdf(joint("j") + joint("j", child="c"), links=("a", "b", "c")), "duplicate joint name 'j'"),
    (urdf(joint(child="zz")), "joint 'j' names unknown link 'zz'"),
    (urdf(joint("j1") + joint("j2", parent="c"), links=("a", "b", "c")),
     "link 'b' has two parent joints"),
    (urdf(joint("j1", parent="a", child="b") + joint("j2", parent="b", child="a")),
     "no root link"),
    (urdf(joint("j1", parent="a", child="b") + joint("j2", parent="c", child="d")
          + joint("j3", parent="d", child="c"), links=("a", "b", "c", "d")), "cycle"),
    (urdf(links=("a", "b")), "several root links"),
    (urdf(links=()), "no root"),
    (urdf(joint(inner='<axis xyz="0 0 0"/>')), "joint 'j'.*axis.*zero"),
    (urdf(joint(inner='<origin xyz="1 two 3"/>')), "joint 'j'.*origin.*not numeric"),
    (urdf(joint(inner='<origin rpy="1 2"/>')), "joint 'j'.*rpy"),
    (urdf(joint(inner='<origin xyz="nan 0 0"/>')), "joint 'j'.*finite"),
    (urdf(joint(inner='<limit lower="x" upper="1"/>')), "joint 'j'.*limit.*not numeric"),
    (urdf(joint(jtype="screw")), "joint 'j': unknown type 'screw'"),
    (urdf('<joint name="j" type="fixed"><child link="b"/></joint>'), "joint 'j': missing <parent"),
    (urdf(joint("j1") + joint("j2", parent="b", child="c", inner='<mimic joint="j1"/>')
          + joint("j3", parent="c", child="d", inner='<mimic joint="j2"/>'),
          links=("a", "b", "c", "d")), "'j3' mimics 'j2', itself a mimic"),
    (urdf(joint("j1", inner='<mimic joint="j2"/>')
          + joint("j2", parent="b", child="c", inner='<mimic joint="j1"/>'),
          links=("a", "b", "c")), "itself a mimic"),
    (urdf(joint("j1", "fixed") + joint("j2", parent="b", child="c", inner='<mimic joint="j1"/>'),
          links=("a", "b", "c")), "mimics 'j1', a fixed joint"),
    (urdf(joint("j1", "floating") + joint("j2", parent="b", child="c",
                                          inner='<mimic joint="j1"/>'),
          links=("a", "b", "c")), "mimics 'j1', a floating joint"),
    (urdf(joint(inner='<mimic joint="j" multiplier="a"/>')), "multiplier.*not numeric"),
    (urdf(joint("j1") + joint("j2", "floating", parent="b", child="c",
                              inner='<mimic joint="j1"/>'), links=("a", "b", "c")),
     "'j2' is floating: it cannot mimic"),
    (urdf(joint("j1", inner='<mimic joint="j3"/>') + joint("j3", "fixed", parent="b", child="c",
                                                            inner='<mimic joint="j1"/>'),
          links=("a", "b", "c")), "mimics 'j3', a fixed joint"),
    ('<robot><link/></robot>', "<link> has no name"),
]


# <mimic> elements that urdfdom (and so Pinocchio) ignores: on a fixed joint,
# or naming a joint that does not exist.  The joint keeps no mimic, and a
# moving one gets a value of its own.
IGNORED_MIMICS = [
    (joint("j1") + joint("j2", "fixed", parent="b", child="c", inner='<mimic joint="j1"/>'),
     "j2", "it is fixed", ("j1",)),
    (joint("j1") + joint("j2", "fixed", parent="b", child="c", inner='<mimic joint="ghost"/>'),
     "j2", "it is fixed", ("j1",)),
    (joint("j1") + joint("j2", parent="b", child="c", inner='<mimic joint="ghost"/>'),
     "j2", "joint 'ghost' does not exist", ("j1", "j2")),
    # j3 mimics j2, whose own mimic is ignored: j2 is actuated, no chain.
    (joint("j1") + joint("j2", parent="b", child="c", inner='<mimic joint="ghost"/>')
     + joint("j3", parent="c", child="d", inner='<mimic joint="j2" multiplier="2"/>'),
     "j2", "joint 'ghost' does not exist", ("j1", "j2")),
]


@pytest.mark.parametrize("joints, name, why, actuated", IGNORED_MIMICS)
def test_ignored_mimic_warns_and_is_dropped(joints, name, why, actuated):
    doc = urdf(joints, links=("a", "b", "c", "d")[:2 + joints.count("<joint") - 1])
    with pytest.warns(UserWarning, match=f"joint '{name}'.*<mimic.*ignored: {why}"):
        m = load_urdf(doc)
    assert m.joint_names == actuated
    j = next(j for j in m.joints if j.name == name)
    assert j.mimic is None
    q = np.arange(1.0, m.nq + 1.0) / 10
    np.testing.assert_allclose(m.poses(q), [reference_poses(m, q)[n] for n in m.names],
                               atol=1e-12, rtol=0)


@pytest.mark.parametrize("doc, message", BAD)
def test_bad_urdf(doc, message):
    with pytest.raises(ValueError, match=message):
        load_urdf(doc)


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [
  <!ENTITY lol "lol">
""" + "".join(f'  <!ENTITY lol{i} "{(f"&lol{i - 1};" if i > 1 else "&lol;") * 10}">\n'
              for i in range(1, 10)) + """]>
<robot name="&lol9;"><link name="a"/></robot>
"""


def external_entity(path):
    return (f'<?xml version="1.0"?>\n'
            f'<!DOCTYPE robot [ <!ENTITY secret SYSTEM "file://{path}"> ]>\n'
            f'<robot name="r"><link name="&secret;"/></robot>')


@pytest.fixture
def no_parser(monkeypatch):
    """Any call into the XML parser fails the test: refusals come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("the XML parser was called")
    monkeypatch.setattr(ET, "fromstring", refuse)
    monkeypatch.setattr(ET, "XMLParser", refuse)


@pytest.mark.usefixtures("no_parser")
def test_untrusted_dtd_refused_before_parsing(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("do not read")
    docs = [BILLION_LAUGHS, external_entity(secret),
            '<!DOCTYPE robot SYSTEM "http://example.invalid/robot.dtd"><robot/>',
            '<!DOCTYPE robot PUBLIC "-//x//y" "robot.dtd"><robot/>',
            '<!doctype robot [<!entity a "b">]><robot/>']
    for doc in docs:
        with pytest.raises(ValueError, match="refused"):
            load_urdf(doc)
        path = tmp_path / "bomb.urdf"
        path.write_text(doc)
        with pytest.raises(ValueError, match="refused"):
            load_urdf(path)
        path.write_bytes(doc.encode("utf-16"))        # not hidden by another encoding
        with pytest.raises(ValueError, match="refused"):
            load_urdf(path)


@pytest.mark.usefixtures("no_parser")
def test_any_doctype_is_refused():
    # Even a declaration with nothing in it: a URDF has no use for one.
    with pytest.raises(ValueError, match=r"document type declaration \(<!DOCTYPE"):
        load_urdf('<?xml version="1.0"?><!DOCTYPE robot><robot name="r"><link name="a"/></robot>')


def test_exported():
    for name in ("Model", "Joint", "load_urdf"):
        assert name in ninpos.__all__ and getattr(ninpos, name) is not None


def test_demo_shows_the_robot():
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "ninpos"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "fr.names:    ['base', 'turntable'" in res.stdout
    assert "tool origin in WCS:" in res.stdout and "arm.poses(Q)" in res.stdout


# -- free, planar and ball joints ---------------------------------------------------------

FREE = urdf(joint("hinge", inner='<origin xyz="0 0 1"/><axis xyz="0 0 1"/>')
            + joint("fly", "floating", parent="b", child="c",
                    inner='<origin xyz="1 0 0" rpy="0 0 0.5"/>')
            + joint("slide", "planar", parent="c", child="d",
                    inner='<origin xyz="0 1 0" rpy="0.5 0 0"/>'),
            links=("a", "b", "c", "d"))


def free_reference(model, q):
    """World poses for ``q`` with SciPy: a free joint is [R(quat) | t], a
    planar one [Rz(theta) | (x, y, 0)], a ball one [R(quat) | 0], each after
    its origin; the root joint of a floating base has the identity origin."""
    world = {}
    joints = {j.child: j for j in model.joints}
    for name in model.names:
        j = joints.get(name)
        jtype = "floating" if j is None else j.type
        if j is None and "root_joint" not in model.joint_names:
            world[name] = np.eye(4)
            continue
        v = None if jtype == "fixed" else q[model.q_slice("root_joint" if j is None
                                                          else j.name)]
        m = np.eye(4)
        if jtype == "floating":
            m[:3, :3] = Rotation.from_quat(v[3:]).as_matrix()
            m[:3, 3] = v[:3]
        elif jtype == "ball":
            m[:3, :3] = Rotation.from_quat(v).as_matrix()
        elif jtype == "planar":
            m[:3, :3] = Rotation.from_euler("z", v[2]).as_matrix()
            m[:2, 3] = v[:2]
        origin = np.eye(4) if j is None else j.origin
        up = np.eye(4) if j is None else world[j.parent]
        if jtype in ("revolute", "continuous", "prismatic"):
            world[name] = up @ motion(j, v[0])
        else:
            world[name] = up @ origin @ m
    return np.array([world[n] for n in model.names])


def test_free_and_planar_joints_layout_and_neutral():
    m = load_urdf(FREE)
    assert m.joint_names == ("hinge", "fly", "slide")
    assert m.nq == 1 + 7 + 3 and m.nv == 1 + 6 + 3
    assert m.q_slice("fly") == slice(1, 8) and m.q_slice("slide") == slice(8, 11)
    np.testing.assert_array_equal(m.q, [0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0])
    assert np.all(np.isinf(m.lower[1:])) and np.all(np.isinf(m.upper[1:]))
    with pytest.raises(KeyError, match="no values"):
        m.q_slice("nope")
    fb = load_urdf(FREE, floating_base=True)
    assert fb.joint_names == ("root_joint", "hinge", "fly", "slide")
    assert fb.nq == 7 + 11 and fb.nv == 6 + 10 and fb.q_slice("root_joint") == slice(0, 7)
    np.testing.assert_array_equal(fb.q[:7], [0, 0, 0, 0, 0, 0, 1])
    assert [j.name for j in fb.joints] == ["hinge", "fly", "slide"]    # the URDF's


@pytest.mark.parametrize("floating_base", [False, True])
def test_free_and_planar_poses_against_scipy(floating_base):
    m = load_urdf(FREE, floating_base=floating_base)
    rng = np.random.default_rng(4)
    Q = np.stack([m.random_q(rng) for _ in range(7)])
    for k in m._quats:
        np.testing.assert_allclose(np.linalg.norm(Q[:, k:k + 4], axis=1), 1.0, atol=1e-15)
    lo = [sl.start for sl in (m.q_slice("fly"),)]
    assert np.all(np.abs(Q[:, lo[0]:lo[0] + 3]) <= 1.0)
    batch = m.poses(Q)
    for b, q in enumerate(Q):
        want = free_reference(m, q)
        m.set_q(q)
        for got in (batch[b], m.poses(q), m.poses(), [m[n].tf_to_WCS() for n in m.names]):
            np.testing.assert_allclose(got, want, atol=1e-12, rtol=0)


def test_set_joint_of_a_free_joint_takes_its_values_and_normalises():
    m = load_urdf(FREE)
    m.set_joint("fly", [1.0, 2.0, 3.0, 0.0, 0.0, 2.0, 2.0])
    np.testing.assert_allclose(m.q[m.q_slice("fly")],
                               [1, 2, 3, 0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(m.poses(), free_reference(m, m.q), atol=1e-12, rtol=0)
    m.set_joints({"slide": np.array([0.5, -0.5, 1.0]), "hinge": 0.25})
    np.testing.assert_array_equal(m.q[m.q_slice("slide")], [0.5, -0.5, 1.0])
    np.testing.assert_allclose(m.poses(), free_reference(m, m.q), atol=1e-12, rtol=0)
    before, q = m.poses(), m.q
    for bad, err, msg in [(0.5, ValueError, "takes 7 values"),
                          ([1, 2, 3], ValueError, "takes 7 values"),
                          ([0, 0, 0, 0, 0, 0, np.nan], ValueError, "finite"),
                          (["a"] * 7, TypeError, "real numeric array"),
                          ([0, 0, 0, 0, 0, 0, 0], ValueError, "quaternion q\\[4:8\\].*zero")]:
        with pytest.raises(err, match=msg):
            m.set_joint("fly", bad)
        np.testing.assert_array_equal(m.poses(), before)
        np.testing.assert_array_equal(m.q, q)


def test_a_zero_quaternion_is_refused_everywhere_and_changes_nothing():
    m = load_urdf(FREE, floating_base=True)
    m.set_q(m.random_q(1))
    before, q = m.poses(), m.q
    for k in (3, 11):           # the root joint's quaternion, then fly's
        bad = m.random_q(2)
        bad[k:k + 4] = 0.0
        with pytest.raises(ValueError, match=f"quaternion q\\[{k}:{k + 4}\\].*zero"):
            m.set_q(bad)
        with pytest.raises(ValueError, match=f"quaternion q\\[{k}:{k + 4}\\].*zero"):
            m.set_q(bad, stamp=1.0)
        with pytest.raises(ValueError, match=f"configuration 1: the quaternion q\\[{k}:"):
            m.poses(np.stack([q, bad]))
        np.testing.assert_array_equal(m.poses(), before)
        np.testing.assert_array_equal(m.q, q)
        assert all(m[x].history()[0].size == 0 for x in m.names)
    tiny = q.copy()             # tiny and huge quaternions normalise without under/overflow
    tiny[3:7] = [0, 0, 1e-300, 1e-300]
    huge = q.copy()
    huge[3:7] = [1e300, 0, 0, 1e300]
    for v in (tiny, huge):
        m.set_q(v)
        np.testing.assert_allclose(np.linalg.norm(m.q[3:7]), 1.0, atol=1e-15)
        np.testing.assert_allclose(m.poses(), free_reference(m, m.q), atol=1e-12, rtol=0)


def test_ball_joint_rows():
    """Ball joints (4 values qx qy qz qw) in the C rows, for formats other
    than URDF: built here from Joint objects."""
    origin = np.eye(4)
    origin[:3, 3] = [0.0, 0.0, 1.0]
    joints = (Joint("ball", "ball", "a", "b", origin, np.array([1.0, 0, 0]), -np.inf,
                    np.inf, None),
              Joint("hinge", "revolute", "b", "c", origin, np.array([0, 1.0, 0]), -1, 1, None))
    m = Model.__new__(Model)
    m._build("balls", "a", ["a", "b", "c"], joints, WCS)
    assert m.nq == 5 and m.nv == 4
    np.testing.assert_array_equal(m.q, [0, 0, 0, 1, 0])
    rng = np.random.default_rng(9)
    Q = np.stack([m.random_q(rng) for _ in range(5)])
    np.testing.assert_allclose(np.linalg.norm(Q[:, :4], axis=1), 1.0, atol=1e-15)
    batch = m.poses(Q)
    for b, q in enumerate(Q):
        want = np.eye(4), origin.copy(), None
        r = np.eye(4)
        r[:3, :3] = Rotation.from_quat(q[:4]).as_matrix()
        hinge = np.eye(4)
        hinge[:3, :3] = Rotation.from_rotvec([0, q[4], 0]).as_matrix()
        want = np.array([np.eye(4), origin @ r, origin @ r @ origin @ hinge])
        m.set_q(q)
        np.testing.assert_allclose(batch[b], want, atol=1e-12, rtol=0)
        np.testing.assert_allclose(m.poses(), want, atol=1e-12, rtol=0)


@pytest.mark.parametrize("doc, message", [
    (urdf(joint("s", "planar") + joint("j2", parent="b", child="c",
                                       inner='<mimic joint="s"/>'), links=("a", "b", "c")),
     "mimics 's', a planar joint"),
    (urdf(joint("j1") + joint("s", "planar", parent="b", child="c",
                              inner='<mimic joint="j1"/>'), links=("a", "b", "c")),
     "'s' is planar: it cannot mimic"),
])
def test_mimics_of_and_on_planar_joints_are_refused(doc, message):
    with pytest.raises(ValueError, match=message):
        load_urdf(doc)


def test_floating_base_refuses_a_joint_named_root_joint():
    with pytest.raises(ValueError, match="'root_joint'"):
        load_urdf(urdf(joint("root_joint")), floating_base=True)
    assert load_urdf(urdf(joint("root_joint"))).joint_names == ("root_joint",)


def test_a_floating_base_model_pickles():
    m = load_urdf(FREE, floating_base=True)
    m.set_q(m.random_q(3))
    m2 = pickle.loads(pickle.dumps(m))
    assert m2.joint_names == m.joint_names and m2.nq == m.nq and m2.nv == m.nv
    np.testing.assert_array_equal(m2.q, m.q)
    np.testing.assert_array_equal(m2.poses(), m.poses())
    q = m.random_q(4)
    np.testing.assert_array_equal(m2.poses(q), m.poses(q))


def test_stamped_set_q_of_free_joints_is_a_joint_states_stream():
    m = load_urdf(FREE, floating_base=True)
    q1, q2 = m.random_q(11), m.random_q(12)
    m.set_q(q2, stamp=2.0)
    m.set_q(q1, stamp=1.0)                  # older: the present stays at q2
    np.testing.assert_allclose(m.q, q2, atol=1e-15, rtol=0)
    np.testing.assert_allclose(m.poses(), free_reference(m, q2), atol=1e-12, rtol=0)
    for t, q in ((1.0, q1), (2.0, q2)):
        np.testing.assert_allclose(m.poses(stamp=t), free_reference(m, q), atol=1e-12, rtol=0)


def test_poses_batch_out_refused_leaves_out_unchanged():
    """poses(Q, out=) writes into out in place, but a batch that will be
    refused (a mimic value that overflows, a zero quaternion) leaves it."""
    urdf = """<robot name="m"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>
      <joint name="k" type="revolute"><parent link="b"/><child link="c"/>
        <mimic joint="j" multiplier="1e300"/></joint></robot>"""
    model = load_urdf(urdf, floating_base=True)
    Q = np.tile(model.q, (3, 1))
    Q[1, 7] = 1e10                                  # 1e300 * 1e10 overflows
    out = np.full((3, len(model), 4, 4), 5.0)
    with pytest.raises(ValueError, match="configuration 1"):
        model.poses(Q, out=out)
    assert (out == 5.0).all()
    Q[1, 7] = 0.5
    Q[2, 3:7] = 0.0                                 # the free joint's quaternion
    with pytest.raises(ValueError, match="configuration 2"):
        model.poses(Q, out=out)
    assert (out == 5.0).all()
    Q[2, 6] = 1.0
    assert model.poses(Q, out=out) is out
    np.testing.assert_array_equal(out, model.poses(Q))
