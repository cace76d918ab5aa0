"""URDFs written in xacro: ``load_urdf(path.xacro, xacro_args=...)``.

The expansion is the optional ``xacro`` package's; the reference is that
package's own ``process_file(path, mappings=...).toxml()`` loaded as a plain
URDF string.  ``import ninpos`` never imports xacro.
"""

import subprocess
import sys

import numpy as np
import pytest

from ninpos import load_urdf

xacro = pytest.importorskip("xacro", reason="the xacro package is the expander "
                            "(pip install 'ninpos[test-peers]')")

ROBOT = """<?xml version="1.0"?>
<robot name="xarm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="length" default="0.5"/>
  <xacro:arg name="prefix" default=""/>
  <xacro:property name="len" value="$(arg length)"/>
  <xacro:macro name="segment" params="name parent axis">
    <link name="$(arg prefix)${name}"/>
    <joint name="$(arg prefix)${name}_joint" type="revolute">
      <parent link="$(arg prefix)${parent}"/>
      <child link="$(arg prefix)${name}"/>
      <origin xyz="0 0 ${len}" rpy="0 ${len / 2} 0"/>
      <axis xyz="${axis}"/>
      <limit lower="-2" upper="2" effort="1" velocity="1"/>
    </joint>
  </xacro:macro>
  <link name="$(arg prefix)base"/>
  <xacro:segment name="upper" parent="base" axis="0 1 0"/>
  <xacro:segment name="lower" parent="upper" axis="1 0 0"/>
</robot>
"""


@pytest.fixture
def robot(tmp_path):
    path = tmp_path / "robot.urdf.xacro"
    path.write_text(ROBOT)
    return path


@pytest.mark.parametrize("args", [None, {}, {"length": "0.25"},
                                  {"length": "1.5", "prefix": "left_"}])
def test_xacro_expands_as_the_xacro_package_does(robot, args):
    want = load_urdf(xacro.process_file(str(robot), mappings=dict(args or {})).toxml())
    got = load_urdf(robot, xacro_args=args) if args is not None else load_urdf(str(robot))
    prefix = (args or {}).get("prefix", "")
    assert got.names == want.names == [prefix + n for n in ("base", "upper", "lower")]
    assert got.joint_names == want.joint_names
    length = float((args or {}).get("length", "0.5"))
    np.testing.assert_allclose(got[prefix + "upper"].tf[:3, 3], [0, 0, length], atol=1e-15)
    rng = np.random.default_rng(1)
    Q = np.stack([got.random_q(rng) for _ in range(4)])
    np.testing.assert_array_equal(got.poses(Q), want.poses(Q))


def test_xacro_args_expand_an_xml_string_too(robot):
    want = load_urdf(xacro.process_file(str(robot), mappings={"length": "2"}).toxml())
    got = load_urdf(ROBOT, xacro_args={"length": "2"})
    q = np.array([0.3, -0.4])
    np.testing.assert_array_equal(got.poses(q), want.poses(q))


@pytest.mark.parametrize("args, err, msg", [
    ({"length": 0.25}, TypeError, "str to str"),
    ({1: "a"}, TypeError, "str to str"),
    ([("length", "1")], TypeError, "mapping"),
])
def test_xacro_args_are_strings(robot, args, err, msg):
    with pytest.raises(err, match=msg):
        load_urdf(robot, xacro_args=args)


def test_bad_xacro_is_a_value_error_naming_the_file(tmp_path):
    path = tmp_path / "bad.xacro"
    path.write_text('<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="r">'
                    '<link name="${undefined_thing}"/></robot>')
    with pytest.raises(ValueError, match="bad.xacro.*xacro"):
        load_urdf(path)


def test_a_dtd_is_refused_before_and_after_xacro(tmp_path):
    path = tmp_path / "dtd.xacro"
    path.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY e "base">]>'
                    '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="r">'
                    '<link name="&e;"/></robot>')
    with pytest.raises(ValueError, match="entity declarations are refused"):
        load_urdf(path)


def test_the_expansion_is_checked_for_a_dtd_too(robot, monkeypatch):
    """The file is checked before xacro reads it, and what xacro returns
    after (here a stand-in expansion that carries a DOCTYPE)."""
    class Doc:
        def toxml(self):
            return '<?xml version="1.0"?><!DOCTYPE robot SYSTEM "x.dtd"><robot name="r"/>'

    monkeypatch.setattr(xacro, "process_file", lambda path, mappings: Doc())
    with pytest.raises(ValueError, match=r"\(expanded by xacro\).*DOCTYPE"):
        load_urdf(robot)


def test_without_the_xacro_package_the_error_says_how_to_install(robot, monkeypatch):
    monkeypatch.setitem(sys.modules, "xacro", None)      # import xacro raises ImportError
    with pytest.raises(ImportError, match=r'pip install "ninpos\[xacro\]"'):
        load_urdf(robot)
    with pytest.raises(ImportError, match=r'pip install "ninpos\[xacro\]"'):
        load_urdf(ROBOT, xacro_args={})


def test_import_ninpos_never_imports_xacro():
    code = ("import sys, ninpos, ninpos.urdf; from ninpos import load_urdf; "
            "print('xacro' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
