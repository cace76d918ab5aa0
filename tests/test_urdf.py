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


def test_free_links_are_left_alone(arm):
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
