"""load_mjcf: each MJCF feature alone against MuJoCo, bad MJCF, qpos batches.

Every feature test builds the same inline MJCF in MuJoCo
(``MjModel.from_xml_string``) and in ninpos and compares every body and site
at ``qpos0`` and at random configurations (``mjcf_check``).  Moving bodies
carry a geom, as MuJoCo needs mass on them; geoms are not frames in ninpos.
"""

import pickle

import numpy as np
import pytest
from mjcf_check import TOL, assert_matches_mujoco, mujoco_data, random_qpos

import ninpos
from ninpos import WCS, Coordsys, MjcfModel, Model, load_mjcf

G = '<geom size=".1"/>'


@pytest.fixture(autouse=True)
def _mujoco_log_in_tmp(tmp_path, monkeypatch):
    """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the current directory."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo is the reference "
                               "(pip install 'ninpos[test-peers]')")


def doc(body, head=""):
    return f"<mujoco>{head}<worldbody>{body}</worldbody></mujoco>"


def check(mujoco, xml, rng, n=3, path=None):
    """ninpos against MuJoCo on ``xml`` at qpos0 and ``n`` random qpos."""
    m = (mujoco.MjModel.from_xml_path(str(path)) if path is not None
         else mujoco.MjModel.from_xml_string(xml))
    model = load_mjcf(path if path is not None else xml)
    assert isinstance(model, Model)
    assert model.nq == m.nq
    np.testing.assert_allclose(model.qpos0, m.qpos0, rtol=0, atol=1e-12)
    assert_matches_mujoco(model, m, m.qpos0)
    for _ in range(n):
        assert_matches_mujoco(model, m, random_qpos(m, rng))
    return model, m


# -- bodies and their orientations -----------------------------------------------------------

ORIENTATIONS = {
    "none": '',
    "quat unnormalised": 'quat="2 0.3 -1 0.5"',
    "axisangle degree": 'axisangle="1 2 3 70"',
    "euler xyz": 'euler="10 -35 120"',
    "xyaxes not orthogonal": 'xyaxes="1 0.2 0 -0.1 2 0.5"',
    "zaxis": 'zaxis="0.3 -1 2"',
    "zaxis +z": 'zaxis="0 0 5"',
    "zaxis -z": 'zaxis="0 0 -1"',
    "xyaxes 180 about y": 'xyaxes="-1 0 0 0 1 0"',
    "xyaxes 180 about x": 'xyaxes="1 0 0 0 -1 0"',
}


@pytest.mark.parametrize("orient", list(ORIENTATIONS.values()), ids=list(ORIENTATIONS))
def test_body_and_site_orientations(mujoco, rng, orient):
    xml = doc(f'<body name="a" pos="1 2 3" {orient}><joint axis="1 1 0"/>{G}'
              f'<site name="s" pos="0.1 0 0.3" {orient}/>'
              f'<body name="b" pos="0 0.5 0" {orient}>{G}<joint type="slide"/></body></body>'
              f'<site name="w" pos="0 0 1" {orient}/>')
    check(mujoco, xml, rng)


@pytest.mark.parametrize("seq", ["xyz", "XYZ", "zyx", "ZYX", "xYz", "Zxz", "yxY"])
def test_euler_sequences(mujoco, rng, seq):
    xml = doc(f'<body name="a" euler="20 -50 75">{G}<freejoint/><site euler="-5 30 100"/>'
              '</body>', f'<compiler eulerseq="{seq}"/>')
    check(mujoco, xml, rng)


@pytest.mark.parametrize("angle", ["degree", "radian"])
def test_compiler_angle(mujoco, rng, angle):
    xml = doc(f'<body pos="0 0 1" euler="0.5 1 1.5">{G}'
              '<joint name="h" ref="0.7" range="-1 1" axis="0 1 0"/>'
              '<body axisangle="0 0 1 1.2">' + G + '<joint type="ball"/></body></body>',
              f'<compiler angle="{angle}"/>')
    model, m = check(mujoco, xml, rng)
    np.testing.assert_allclose([model.lower[0], model.upper[0]], m.jnt_range[0], atol=1e-12)
    assert np.isinf(model.lower[1:]).all()


@pytest.mark.parametrize("rng_attr, limited", [("-1 1", True), ("1 -1", False),
                                                ("0.5 0.5", False)])
def test_autolimits_limit_only_an_increasing_range(mujoco, rng, rng_attr, limited):
    model, m = check(mujoco, doc(f'<body>{G}<joint range="{rng_attr}"/></body>'), rng)
    assert bool(m.jnt_limited[0]) is limited
    if limited:
        np.testing.assert_allclose([model.lower[0], model.upper[0]], m.jnt_range[0],
                                   atol=1e-12)
    else:
        assert model.lower[0] == -np.inf and model.upper[0] == np.inf


def test_default_angle_is_degree(mujoco, rng):
    model, m = check(mujoco, doc(f'<body euler="90 0 0">{G}<joint ref="90"/></body>'), rng)
    assert model.qpos0[0] == pytest.approx(np.pi / 2)


# -- sites ------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["capsule", "cylinder", "box", "ellipsoid"])
def test_site_fromto(mujoco, rng, kind):
    xml = doc(f'<body pos="0 0 1" euler="10 20 30">{G}<joint/>'
              f'<site type="{kind}" size=".01 .1" fromto=".4 -.02 .1 .3 0 .2"/>'
              f'<site type="{kind}" size=".01 .1" fromto="0 0 0 0 0 1"/>'
              f'<site type="{kind}" size=".01 .1" fromto="0 0 1 0 0 0"/></body>')
    check(mujoco, xml, rng)


# -- joints -----------------------------------------------------------------------------------

JOINTS = {
    "hinge anchor axis ref": '<joint pos="0.1 -0.2 0.3" axis="1 2 -0.5" ref="40"/>',
    "slide anchor axis ref": '<joint type="slide" pos="0 1 0" axis="0 3 4" ref="0.25"/>',
    "ball anchor": '<joint type="ball" pos="0.2 0 -0.1"/>',
    "free": '<joint type="free" pos="1 1 1"/>',
    "freejoint": '<freejoint name="root"/>',
    "three hinges, anchors": '<joint axis="1 0 0" pos="0 0 .1"/><joint axis="0 1 0" '
                             'pos=".2 0 0" ref="30"/><joint axis="0 0 1" pos="0 .3 0"/>',
    "hinge slide hinge": '<joint axis="1 0 0" pos="0 0 .1"/><joint type="slide" axis="0 1 1" '
                         'pos="1 0 0" ref=".5"/><joint axis="0 0 1" pos="0 .3 0" ref="-20"/>',
    "hinges then ball": '<joint axis="1 0 0" pos=".1 0 0"/><joint type="slide" axis="0 0 1"/>'
                        '<joint axis="0 1 0" pos="0 .4 0"/><joint type="ball" pos="0 0 .2"/>',
    "ball then slides": '<joint type="ball" pos="0 0 .2"/><joint type="slide" axis="1 0 0" '
                        'pos="0 1 0"/><joint type="slide" axis="0 1 1"/>',
    "slides": '<joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0" ref="1"/>'
              '<joint type="slide" axis="0 0 1" pos="3 3 3"/>',
}


@pytest.mark.parametrize("joints", list(JOINTS.values()), ids=list(JOINTS))
def test_joints(mujoco, rng, joints):
    xml = doc(f'<body name="a" pos="1 0 0.5" euler="30 0 60">{joints}{G}<site pos="0 0 1"/>'
              f'<body name="b" pos="0 0 -.5" xyaxes="0 1 0 -1 0 0">{G}'
              '<joint pos="0 .1 .2" axis="0 1 0" ref="10"/><site pos=".3 0 0"/></body></body>')
    model, m = check(mujoco, xml, rng)
    assert [j.name for j in model.joints] == [m.joint(i).name or f"#{i}"
                                              for i in range(m.njnt)]


def test_joint_frames_are_mujoco_anchors_and_axes(mujoco, rng):
    """A hinge's or ball's frame is at MuJoCo's xanchor; a hinge's axis there
    is xaxis."""
    xml = doc(f'<body pos="1 0 0.5" euler="30 0 60">{JOINTS["hinges then ball"]}{G}'
              f'<body pos="0 0 -.5">{G}<joint name="knee" pos="0 .1 .2" axis="0 1 1"/></body>'
              '</body>')
    m = mujoco.MjModel.from_xml_string(xml)
    model = load_mjcf(xml)
    for _ in range(3):
        qpos = random_qpos(m, rng)
        d = mujoco_data(m, qpos)
        model.set_qpos(qpos)
        for j, joint in enumerate(model.joints):
            tf = model[f"joint:{joint.name}"].tf_to_WCS()
            if m.jnt_type[j] != 2:                   # slide: MuJoCo's anchor is before it
                np.testing.assert_allclose(tf[:3, 3], d.xanchor[j], atol=TOL)
            if m.jnt_type[j] in (2, 3):
                np.testing.assert_allclose(tf[:3, :3] @ joint.axis, d.xaxis[j], atol=TOL)


def test_ref_is_the_defined_pose(mujoco):
    """At qpos == ref every body is where the document puts it."""
    xml = doc(f'<body name="a" pos="1 2 3" euler="10 20 30">{G}<joint ref="45"/>'
              '<joint type="slide" ref="0.3"/></body>')
    model = load_mjcf(xml)
    ref = ninpos.transforms.from_euler("XYZ", [10, 20, 30], [1, 2, 3], degrees=True)
    np.testing.assert_allclose(model["a"].tf_to_WCS(), ref, atol=1e-12)
    np.testing.assert_allclose(model.qpos0, [np.pi / 4, 0.3])


# -- defaults, frames, includes ------------------------------------------------------------

DEFAULTS = """
<default>
  <joint axis="1 0 0" pos="0 0 .1"/>
  <site pos="0 0 .5" euler="0 90 0"/>
  <default class="a">
    <joint axis="0 1 0" ref="20"/>
    <site quat="0 1 0 0"/>
    <default class="b"><joint type="slide" axis="0 0 1"/><site zaxis="1 1 0" pos="1 0 0"/></default>
  </default>
  <default class="c"><joint type="ball" pos=".3 0 0"/></default>
</default>"""


def test_default_classes(mujoco, rng):
    xml = doc(f'<body name="p" pos="0 0 1">{G}<joint/><site/>'
              f'<body name="q" childclass="a">{G}<joint/><site/><joint class="b"/>'
              f'<site class="b"/><site class="main" euler="0 0 30"/>'
              f'<body name="r" childclass="b" pos="1 0 0">{G}<joint/><site/>'
              f'<joint class="a" axis="1 1 1"/><site class="c"/></body>'
              f'<body name="s" pos="0 1 0">{G}<joint class="c"/><site/></body></body></body>',
              DEFAULTS)
    check(mujoco, xml, rng)


def test_frames(mujoco, rng):
    xml = doc(f'<frame pos="1 0 0" euler="0 0 90"><site name="w"/>'
              f'<frame pos="1 0 0" axisangle="1 0 0 30"><body name="a" pos="0 1 0">{G}'
              f'<frame pos="0 0 .2" zaxis="1 0 1"><joint axis="1 0 0" pos="0 .1 0"/>'
              f'<site name="s" pos=".1 0 0"/><body name="b" pos="0 0 .3">{G}<joint/></body>'
              f'</frame><joint type="slide" axis="0 1 0"/><site name="t"/></body></frame></frame>'
              f'<frame childclass="a" quat="1 0 1 0"><body name="c">{G}<joint/><site/></body>'
              '</frame>', DEFAULTS)
    check(mujoco, xml, rng)


def test_several_worldbodies_and_unnamed(mujoco, rng):
    xml = (f'<mujoco><worldbody><body pos="1 0 0">{G}<joint/><site/>'
           f'<body>{G}<joint type="ball"/><site/></body></body><site/></worldbody>'
           f'<worldbody><body name="x">{G}<freejoint/><site/></body><site/></worldbody>'
           '</mujoco>')
    model, m = check(mujoco, xml, rng)
    assert model.body_names == ("world", "#1", "#2", "x")
    assert model.site_names == ("site:#0", "site:#1", "site:#2", "site:#3", "site:#4")


def test_include_relative_to_the_including_file(mujoco, rng, tmp_path):
    (tmp_path / "parts" / "deep").mkdir(parents=True)
    (tmp_path / "main.xml").write_text(
        '<mujoco><compiler angle="radian"/><include file="parts/defaults.xml"/>'
        '<worldbody><include file="parts/arm.xml"/></worldbody></mujoco>')
    (tmp_path / "parts" / "defaults.xml").write_text(
        '<mujoco><default><joint axis="0 1 0"/></default></mujoco>')
    (tmp_path / "parts" / "arm.xml").write_text(
        f'<mujoco><body name="arm" pos="0 0 1">{G}<joint ref="0.5"/>'
        '<include file="deep/hand.xml"/></body></mujoco>')
    (tmp_path / "parts" / "deep" / "hand.xml").write_text(
        f'<mujoco><body name="hand" pos="0 0 .5">{G}<joint/><site name="tip"/></body></mujoco>')
    model, m = check(mujoco, None, rng, path=tmp_path / "main.xml")
    assert model.body_names == ("world", "arm", "hand")
    assert model.qpos0[0] == 0.5                    # the compiler of the main file


def test_include_from_a_string_is_relative_to_the_current_directory(tmp_path, monkeypatch):
    (tmp_path / "b.xml").write_text(f'<mujoco><body name="b">{G}</body></mujoco>')
    monkeypatch.chdir(tmp_path)
    model = load_mjcf(doc('<include file="b.xml"/>'))
    assert model.body_names == ("world", "b")


def test_parent_and_path_like(tmp_path):
    (tmp_path / "m.xml").write_text(doc(f'<body name="a" pos="1 0 0">{G}<joint/></body>'))
    base = Coordsys(WCS, ninpos.transforms.translation([0, 0, 2]))
    model = load_mjcf(tmp_path / "m.xml", parent=base)
    np.testing.assert_allclose(model["a"].tf_to_WCS()[:3, 3], [1, 0, 2])
    assert model.name == "MuJoCo Model"
    assert load_mjcf(doc("").replace("<mujoco>", '<mujoco model="m">')).name == "m"


# -- qpos in and out, batches ---------------------------------------------------------------

TREE = doc(f'<body name="base" pos="0 0 1">{G}<freejoint/>'
           f'<body name="a" pos=".2 0 0">{G}<joint axis="0 1 0" ref="30" pos="0 0 .1"/>'
           '<joint type="slide" axis="1 0 0"/><site name="s" pos=".1 0 0"/>'
           f'<body name="b">{G}<joint type="ball" pos="0 .1 0"/><site name="t" pos="0 0 .2"/>'
           '</body></body></body>')


def test_batch_poses_equal_one_at_a_time(rng):
    model = load_mjcf(TREE)
    Q = np.tile(model.qpos0, (6, 1))
    Q[:, :3] = rng.uniform(-1, 1, (6, 3))
    for k in (3, 9):                                # the quaternions
        u = rng.standard_normal((6, 4))
        Q[:, k:k + 4] = u / np.linalg.norm(u, axis=1, keepdims=True)
    Q[:, 7:9] = rng.uniform(-2, 2, (6, 2))
    Q[1, 3:7] *= 5.0                                # normalised as MuJoCo does
    batch = model.poses(qpos=Q)
    assert batch.shape == (6, len(model.names), 4, 4)
    before = model.q
    np.testing.assert_array_equal(model.q, before)  # poses(qpos=) leaves the model
    for b in range(6):
        model.set_qpos(Q[b])
        np.testing.assert_allclose(batch[b], model.poses(), rtol=0, atol=1e-15)
        np.testing.assert_allclose(model.poses(qpos=Q[b]), batch[b], rtol=0, atol=1e-15)
    sel = model.poses(qpos=Q, names=["site:t", "a"])
    at = {n: i for i, n in enumerate(model.names)}
    np.testing.assert_array_equal(sel, batch[:, [at["site:t"], at["a"]]])
    out = np.empty_like(batch)
    assert model.poses(qpos=Q, out=out) is out
    np.testing.assert_array_equal(out, batch)


def test_batch_against_mujoco(mujoco, rng):
    m = mujoco.MjModel.from_xml_string(TREE)
    model = load_mjcf(TREE)
    Q = np.array([random_qpos(m, rng) for _ in range(5)])
    batch = model.poses(qpos=Q)
    for b in range(5):
        assert_matches_mujoco(model, m, Q[b], poses=batch[b])


def test_qpos_reads_back_and_q_layout():
    model = load_mjcf(TREE)
    np.testing.assert_allclose(model.qpos, model.qpos0)
    qpos = model.qpos0.copy()
    qpos[3:7] = [0, 0, 2, 0]                        # qw qx qy qz, not unit
    qpos[9:13] = [0.5, 0.5, 0.5, 0.5]
    model.set_qpos(qpos)
    np.testing.assert_allclose(model.qpos[3:7], [0, 0, 1, 0])
    np.testing.assert_allclose(model.q[3:7], [0, 1, 0, 0])          # qx qy qz qw
    np.testing.assert_allclose(model.q[9:13], [0.5, 0.5, 0.5, 0.5])
    assert model.joint_names == ("#0", "#1", "#2", "#3")
    assert [j.type for j in model.joints] == ["floating", "revolute", "prismatic", "ball"]
    np.testing.assert_allclose(model.poses(model.q), model.poses(qpos=model.qpos), atol=1e-15)


@pytest.mark.parametrize("bad, exc", [
    (np.zeros(12), ValueError), (np.full(13, np.nan), ValueError), ("x" * 13, TypeError),
    (np.ones(13, dtype=bool), TypeError), (np.zeros((2, 13)), ValueError),
    ([0, 0, 0, 0, 0, 0, 0, 0.1, 0, 1, 0, 0, 0], ValueError),       # zero quaternion
])
def test_bad_qpos_changes_nothing(bad, exc):
    model = load_mjcf(TREE)
    qpos = model.qpos0.copy()
    qpos[7] = 0.4
    model.set_qpos(qpos)
    before, poses = model.qpos, model.poses()
    with pytest.raises(exc):
        model.set_qpos(bad)
    with pytest.raises(exc):
        model.poses(qpos=bad if np.ndim(bad) != 2 else np.zeros((2, 12)))
    np.testing.assert_array_equal(model.qpos, before)
    np.testing.assert_array_equal(model.poses(), poses)


def test_poses_takes_q_or_qpos_not_both():
    model = load_mjcf(TREE)
    with pytest.raises(ValueError, match="not both"):
        model.poses(model.q, qpos=model.qpos0)
    with pytest.raises(ValueError, match="stamp"):
        model.poses(qpos=model.qpos0, stamp=1.0)


def test_pickle_and_remove():
    model = load_mjcf(TREE)
    qpos = model.qpos0.copy()
    qpos[7] = 1.1
    model.set_qpos(qpos)
    model.add("tool", "site:t", np.eye(4))
    back = pickle.loads(pickle.dumps(model))
    assert isinstance(back, MjcfModel)
    assert back.names == model.names and back.body_names == model.body_names
    np.testing.assert_array_equal(back.poses(), model.poses())
    np.testing.assert_array_equal(back.qpos, model.qpos)
    with pytest.raises(ValueError, match="frame of the MJCF"):
        back.remove("site:s")
    back.remove("tool")
    qpos[7] = -0.3
    back.set_qpos(qpos)
    np.testing.assert_allclose(back.poses(names=["a"]), model.poses(qpos=qpos, names=["a"]))


# -- bad MJCF ------------------------------------------------------------------------------------

def body(inner, attrs=""):
    return doc(f'<body name="b" {attrs}>{G}{inner}</body>')


BAD = {
    "malformed": ("<mujoco><worldbody>", "malformed XML"),
    "empty": ("  ", "empty MJCF"),
    "root": ("<robot/>", "root element is <robot>"),
    "doctype": ('<!DOCTYPE mujoco []><mujoco/>', "document type declaration"),
    "entity": ('<!DOCTYPE m [<!ENTITY x "1">]><mujoco/>', "entity"),
    "garbage pos": (body("", 'pos="1 2 x"'), r"<body name='b'>.*pos='1 2 x'.*not numeric"),
    "short pos": (body("", 'pos="1 2"'), r"<body name='b'>.*pos='1 2'.*3 finite"),
    "nan pos": (body("", 'pos="1 nan 2"'), r"pos='1 nan 2'.*finite"),
    "inf euler": (body("", 'euler="inf 0 0"'), r"euler='inf 0 0'.*finite"),
    "zero quat": (body("", 'quat="0 0 0 0"'), r"<body name='b'>: quat='0 0 0 0' is zero"),
    "short quat": (body("", 'quat="1 0 0"'), r"quat='1 0 0'.*4 finite"),
    "two orientations": (body("", 'quat="1 0 0 0" euler="0 0 0"'), "several orientations"),
    "frame two orientations": (doc('<frame zaxis="0 0 1" euler="0 0 0"/>'),
                               "<frame> of body 'world': several orientations"),
    "default two orientations": ('<mujoco><default><site quat="1 0 0 0" zaxis="0 0 1"/>'
                                 '</default></mujoco>', "<site>: several orientations"),
    "zero axisangle": (body("", 'axisangle="0 0 0 30"'), "axis of axisangle"),
    "xyaxes parallel": (body("", 'xyaxes="1 0 0 2 0 0"'), "y axis of xyaxes"),
    "zero zaxis": (body("", 'zaxis="0 0 0"'), "zaxis='0 0 0' is zero"),
    "unknown joint type": (body('<joint name="j" type="screw"/>'),
                           r"<joint name='j'>: unknown joint type='screw'"),
    "zero axis": (body('<joint name="j" axis="0 0 0"/>'), r"<joint name='j'>: axis='0 0 0'"),
    "tiny axis": (body('<joint axis="1e-20 0 0"/>'), r"<joint> of body 'b': axis="),
    "garbage ref": (body('<joint name="j" ref="abc"/>'), r"<joint name='j'>.*ref='abc'"),
    "range reversed": (body('<joint name="j" limited="true" range="1 -1"/>'),
                       r"<joint name='j'>: range="),
    "range empty": (body('<joint name="j" limited="true" range="0.5 0.5"/>'),
                    r"<joint name='j'>: range="),
    "limited, no range": (body('<joint name="j" limited="true"/>'), "needs a range"),
    "limited garbage": (body('<joint limited="yes"/>'), "limited='yes'"),
    "unknown class": (body('<joint class="nope"/>'), "unknown default class 'nope'"),
    "unknown childclass": (body("", 'childclass="nope"'), "unknown childclass 'nope'"),
    "nested default no class": ('<mujoco><default><default/></default></mujoco>',
                                "nested <default> needs a class"),
    "repeated class": ('<mujoco><default><default class="a"/><default class="a"/></default>'
                       '</mujoco>', "repeated default class 'a'"),
    "repeated body": (doc(f'<body name="a">{G}</body><body name="a">{G}</body>'),
                      "repeated body name 'a'"),
    "repeated site": (doc('<site name="s"/><site name="s"/>'), "repeated site name 's'"),
    "nested free": (doc(f'<body name="a">{G}<body name="c">{G}<freejoint/></body></body>'),
                    "free joint must be in a top-level body"),
    "free and hinge": (body('<freejoint/><joint name="h"/>'), "more than 6 degrees"),
    "ball then hinge": (body('<joint type="ball"/><joint name="h"/>'),
                        r"<joint name='h'>: a ball joint before it"),
    "joint in world": (doc('<joint name="j"/>'), "world body cannot have joints"),
    "bad angle": ('<mujoco><compiler angle="grad"/></mujoco>', "angle='grad'"),
    "bad eulerseq": ('<mujoco><compiler eulerseq="xyw"/></mujoco>', "eulerseq='xyw'"),
    "alignfree": ('<mujoco><compiler alignfree="true"/></mujoco>', "alignfree"),
    "global coordinates": ('<mujoco><compiler coordinate="global"/></mujoco>', "coordinate"),
    "replicate": (doc('<replicate count="2"><site/></replicate>'), "<replicate>.*not supported"),
    "composite": (body('<composite type="grid" count="2 2 1"/>'), "<composite>.*generates"),
    "unknown element": (body("<bone/>"), "unknown element <bone>"),
    "site fromto sphere": (body('<site name="s" fromto="0 0 0 1 0 0"/>'),
                           r"<site name='s'>: fromto needs type"),
    "include no file": (doc("<include/>"), "<include>: missing attribute 'file'"),
    "include missing": (doc('<include file="/nonexistent/x.xml"/>'), "no such file"),
    "free align": (body('<freejoint align="true"/>'), "align='true'"),
}


@pytest.mark.parametrize("xml, match", list(BAD.values()), ids=list(BAD))
def test_bad_mjcf(xml, match):
    with pytest.raises(ValueError, match=match):
        load_mjcf(xml)


def test_bad_mjcf_is_refused_by_mujoco_too(mujoco):
    """The refusals that MuJoCo shares (not the unsupported elements)."""
    shared = ["garbage pos", "short pos", "zero quat", "two orientations",
              "frame two orientations", "default two orientations", "unknown joint type",
              "zero axis", "tiny axis", "unknown class", "repeated body", "nested free",
              "free and hinge", "ball then hinge", "site fromto sphere", "include missing",
              "bad angle", "range reversed", "range empty", "limited, no range"]
    for key in shared:
        with pytest.raises(ValueError):
            mujoco.MjModel.from_xml_string(BAD[key][0])


def test_include_cycle_and_twice(tmp_path):
    (tmp_path / "a.xml").write_text(doc('<include file="sub/b.xml"/>'))
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.xml").write_text('<mujoco><include file="../a.xml"/></mujoco>')
    with pytest.raises(ValueError, match="include cycle"):
        load_mjcf(tmp_path / "a.xml")
    (tmp_path / "c.xml").write_text(f'<mujoco><body name="c">{G}</body></mujoco>')
    (tmp_path / "d.xml").write_text(doc('<include file="c.xml"/><include file="c.xml"/>'))
    with pytest.raises(ValueError, match="already included"):
        load_mjcf(tmp_path / "d.xml")


@pytest.mark.parametrize("text, match", [
    ('<!DOCTYPE m [<!ENTITY x SYSTEM "/etc/passwd">]><mujoco/>', "entity"),
    ("<robot/>", "not <mujoco>"),
    ("<mujoco>", "malformed XML"),
    ('<mujoco><body name="x" pos="a"/></mujoco>', r"x.xml: <body name='x'>: <body pos='a'>"),
])
def test_bad_included_file_is_named(tmp_path, text, match):
    (tmp_path / "x.xml").write_text(text)
    (tmp_path / "m.xml").write_text(doc('<include file="x.xml"/>'))
    with pytest.raises(ValueError, match=match):
        load_mjcf(tmp_path / "m.xml")


def test_bad_source_types():
    with pytest.raises(TypeError, match="MJCF"):
        load_mjcf(3.0)
    with pytest.raises(TypeError, match="Rigid3"):
        load_mjcf(doc(""), parent=Coordsys(WCS, np.zeros(3), traits=ninpos.Offset3))
    with pytest.raises(FileNotFoundError):
        load_mjcf("/nonexistent/model.xml")


def test_refused_batch_leaves_out_unchanged():
    """poses(qpos=Q, out=) writes into out as it goes, unless a configuration
    will be refused (a zero quaternion): then out stays as it was."""
    model = load_mjcf(TREE)
    Q = np.tile(model.qpos0, (4, 1))
    Q[2, 9:13] = 0.0                                # the ball's quaternion
    out = np.full((4, len(model.names), 4, 4), 7.0)
    with pytest.raises(ValueError, match="configuration 2"):
        model.poses(qpos=Q, out=out)
    assert (out == 7.0).all()
    Q[2, 9] = 1.0
    assert model.poses(qpos=Q, out=out) is out
    np.testing.assert_array_equal(out, model.poses(qpos=Q))


def test_any_depth_reads():
    """Bodies, frames and default classes nest to any depth (no recursion)."""
    n = 3000
    xml = ("<mujoco><default>"
           + "".join(f'<default class="c{i}"><joint axis="1 0 {i}"/>' for i in range(n))
           + "</default>" * n + "</default><worldbody>"
           + "".join(f'<body name="b{i}" pos="0 0 .1"><frame pos="0 .1 0">' for i in range(n))
           + f'<joint class="c{n - 1}"/><site name="tip"/>' + "</frame></body>" * n
           + "</worldbody></mujoco>")
    model = load_mjcf(xml)
    assert len(model.body_names) == n + 1
    tip = model.poses(names=["site:tip"])[0]
    np.testing.assert_allclose(tip[:3, 3], [0, 0.1 * n, 0.1 * n], rtol=1e-12)
    np.testing.assert_allclose(model.joints[0].axis, np.array([1, 0, n - 1]) / np.hypot(1, n - 1))


def test_jacobian_against_mujoco(mujoco, rng):
    """Joint frames sit on their axes, so the model's Jacobian (hinges and
    slides) is MuJoCo's mj_jacSite: linear rows at the site, world axes."""
    xml = doc(f'<body name="a" pos="1 0 0.5" euler="30 0 60">'
              f'{JOINTS["hinge slide hinge"]}{G}<body pos="0 0 -.5" xyaxes="0 1 0 -1 0 0">{G}'
              '<joint pos="0 .1 .2" axis="0 1 1" ref="10"/><site name="tip" pos=".3 0 .1"/>'
              '</body></body>')
    m = mujoco.MjModel.from_xml_string(xml)
    model = load_mjcf(xml)
    for _ in range(3):
        qpos = random_qpos(m, rng)
        d = mujoco_data(m, qpos)
        mujoco.mj_comPos(m, d)                      # the dof axes mj_jacSite reads
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, 0)
        model.set_qpos(qpos)
        J = model.jacobian("site:tip", frame="aligned")
        np.testing.assert_allclose(J, np.vstack([jacp, jacr]), rtol=0, atol=TOL)
