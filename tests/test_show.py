"""Seeing the tree: show_tree's drawing, to_dot parsed back by pydot, plot_frames under
Agg, and ``python -m ninpos.show`` (docs/design.md, "Named frames and robot models")."""

import doctest
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ninpos
import ninpos._show
from ninpos import WCS, Coordsys, Frames, load_urdf, mapCS, plot_frames, show_tree, to_dot
from ninpos import transforms as T

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"
LINE = re.compile(r"^(?:\(\+(\d+)\) )?((?:│   |    )*)(├── |└── )?(.*)$")


def parse(drawing):
    """(depth, connector, text) per line of a show_tree drawing."""
    out = []
    for line in drawing.split("\n"):
        m = LINE.match(line)
        hidden, bars, conn, text = m.groups()
        depth = int(hidden or 0) + len(bars) // 4 + (1 if conn else 0)
        out.append((depth, conn, text))
    return out


def check_structure(rows, parent_label):
    """Every line's parent is the nearest line above it one level up; the
    connector says whether a later sibling follows."""
    stack = []                                  # labels of the open ancestors
    for k, (depth, conn, text) in enumerate(rows):
        label = text.split(" [")[0]
        assert depth <= len(stack), f"line {k} {text!r} jumps in depth"
        del stack[depth:]
        expected = stack[-1] if stack else None
        assert parent_label[label] == expected, (label, expected)
        assert (conn is None) == (depth == 0)
        if conn is not None:
            later = next((d for d, _, _ in rows[k + 1:] if d <= depth), None)
            assert (conn == "├── ") == (later == depth), (k, text)
        stack.append(label)


@st.composite
def forests(draw):
    n = draw(st.integers(1, 25))
    parents = [draw(st.integers(-1, i - 1)) for i in range(n)]
    locked = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    order = draw(st.permutations(range(n)))
    subset = draw(st.lists(st.sampled_from(range(n)), min_size=1, unique=True))
    return parents, locked, order, subset


@settings(max_examples=60, deadline=None)
@given(forests())
def test_show_tree_on_random_forests(forest):
    parents, locked, order, subset = forest
    cs = []
    for i, p in enumerate(parents):
        cs.append(Coordsys(WCS if p < 0 else cs[p], T.translation([i, 0.0, 0.0]), name=f"n{i}"))
    for i in range(len(cs)):
        if locked[i]:
            cs[i].lock()
    # All handles, in any order: every frame once, the world on top.
    rows = parse(show_tree([cs[i] for i in order]))
    labels = [text.split(" [")[0] for _, _, text in rows]
    assert labels[0] == "WCS"
    assert sorted(labels[1:]) == sorted(f"n{i}" for i in range(len(cs)))
    parent_label = {"WCS": None}
    parent_label.update({f"n{i}": ("WCS" if p < 0 else f"n{p}") for i, p in enumerate(parents)})
    check_structure(rows, parent_label)
    for _, _, text in rows[1:]:
        i = int(text.split(" [")[0][1:])
        assert ("[locked]" in text) == locked[i]
    # A subset draws exactly the frames it spans up to the world.
    spanned = set()
    for i in subset:
        while i >= 0:
            spanned.add(f"n{i}")
            i = parents[i]
    labels = [text.split(" [")[0] for _, _, text in parse(show_tree([cs[i] for i in subset]))]
    assert sorted(labels) == sorted(spanned | {"WCS"})


def test_show_tree_frames_and_str():
    fr = Frames()
    fr.add("base", "world", T.translation([1.0, 0, 0]))
    fr.add("arm", "base")
    fr.add("cam", "world")
    fr.set("tool", "flange", np.eye(4))           # "flange" is unconnected
    fr["arm"].name = "renamed"                   # labels come from the registry
    fr["cam"].lock()
    expected = "\n".join([
        "world",
        "├── base",
        "│   └── arm",
        "├── cam [locked]",
        "└── flange [unconnected]",
        "    └── tool",
    ])
    assert show_tree(fr) == expected
    assert str(fr) == expected
    assert "\n" not in repr(fr) and repr(fr).startswith("<Frames")


def test_show_tree_model_and_unnamed():
    m = load_urdf(ARM)
    rows = parse(show_tree(m))
    assert [t for _, _, t in rows] == m.names        # the arm's names are in tree order
    check_structure(rows, {n: m.parent_of(n) for n in m.names})
    a = Coordsys(WCS, np.eye(4))
    b = Coordsys(a, np.eye(4), name="b")
    assert show_tree([b]) == "WCS\n└── <unnamed>\n    └── b"
    c2 = Coordsys(None, np.eye(3), name="flat", traits=ninpos.Rigid2)
    assert show_tree([b, c2]).split("\n") == [
        "WCS Rigid3", "└── <unnamed>", "    └── b", "WCS Rigid2", "└── flat"]


def test_show_tree_150000_deep():
    n = 150_000
    cs = Coordsys(WCS, np.eye(4), name="c0")
    first = cs
    for i in range(1, n):
        cs = Coordsys(cs, np.eye(4), name=f"c{i}")
    drawing = show_tree([cs, first])
    rows = parse(drawing)
    assert len(rows) == n + 1
    assert [d for d, _, _ in rows[:40]] == list(range(40))
    assert rows[-1] == (n, "└── ", f"c{n - 1}")
    assert all(rows[k][0] == k for k in range(0, n + 1, 997))
    # Linear size: at most MAX_INDENT levels of indentation a line, plus a counter.
    assert max(map(len, drawing.split("\n"))) < 4 * ninpos._show.MAX_INDENT + 30
    dot = to_dot([cs])
    assert dot.count(" -> ") == n


def test_bad_input():
    for bad in (5, "abc", None):
        with pytest.raises(TypeError, match="Frames, a Model or an iterable of Coordsys"):
            show_tree(bad)
    with pytest.raises(TypeError, match="item 1 is a int"):
        to_dot([Coordsys(WCS, np.eye(4)), 3])


def test_history_summary():
    base = Coordsys(WCS, np.eye(4), name="base")
    cam = Coordsys(base, T.translation([0, 0, 2.0]), name="cam")
    for k in range(11):
        cam.set_tf(T.translation([0, 0, 2.0]), stamp=10.0 + 0.1 * k)
    one = Coordsys(base, np.eye(4), name="one")
    one.set_tf(np.eye(4), stamp=5.0)
    static = Coordsys(base, np.eye(4), name="static")   # no samples: no mark
    lines = show_tree([cam, one, static]).split("\n")
    assert lines[2] == "    ├── cam [history: 11 samples from 10 s over 1 s, 10 Hz]"
    assert lines[3] == "    ├── one [history: 1 sample at 5 s]"
    assert lines[4] == "    └── static"
    dot = to_dot([cam])
    assert 'label="t = [0, 0, 2]\\nsamples: 11\\nfrom: 10 s\\nspan: 1 s\\nrate: 10 Hz"' in dot


def test_history_summary_of_epoch_stamps():
    """Bag stamps print as a UTC date, with the span and rate in seconds."""
    cam = Coordsys(WCS, np.eye(4), name="cam")
    for k in range(51):
        cam.set_tf(np.eye(4), stamp=1_700_000_000.25 + 0.02 * k)
    line = show_tree([cam]).split("\n")[1]
    assert line == ("└── cam [history: 51 samples from 2023-11-14 22:13:20.250 UTC over "
                    "1 s, 50 Hz]"), line
    assert "from: 2023-11-14 22:13:20.250 UTC" in to_dot([cam])


def test_docstring_examples():
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(ninpos._show):
        if test.name.endswith(".plot_frames"):
            continue                    # draws: test_plot_frames_docstring_example
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted > 0 and result.failed == 0


def test_plot_frames_docstring_example(plt):
    (test,) = [t for t in doctest.DocTestFinder().find(ninpos._show)
               if t.name.endswith(".plot_frames")]
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted > 0 and result.failed == 0


# -- to_dot -------------------------------------------------------------------------------

def _pydot_graph(src):
    pydot = pytest.importorskip("pydot", reason="pydot parses the DOT back "
                                                "(pip install 'ninpos[test-peers]')")
    (g,) = pydot.graph_from_dot_data(src)
    return g


def _numbers(label):
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?", label)]


def test_to_dot_parsed_by_pydot():
    m = load_urdf(ARM)
    m.set_q(np.linspace(0.2, 0.9, m.nq))
    g = _pydot_graph(to_dot(m))
    nodes = {n.get_name(): n.get_label().strip('"') for n in g.get_nodes()
             if n.get_name() not in ("node", "edge", "graph")}
    assert sorted(nodes.values()) == sorted(m.names)
    by_label = {v: k for k, v in nodes.items()}
    edges = {(e.get_source(), e.get_destination()): e.get_label().strip('"')
             for e in g.get_edges()}
    expected = {(by_label[m.parent_of(n)], by_label[n]) for n in m.names if m.parent_of(n)}
    assert set(edges) == expected and len(g.get_edges()) == len(expected)
    for (_, child), label in edges.items():
        t = mapCS(m[nodes[child]], m[m.parent_of(nodes[child])]).tf[:3, 3]
        np.testing.assert_allclose(_numbers(label), t, atol=1e-5)


def test_to_dot_quotes_and_marks():
    a = Coordsys(WCS, T.translation([1e-7, -2.5, 3e6]), name='we"ird\\name')
    a.lock()
    g = _pydot_graph(to_dot([a]))
    labels = [n.get_label() for n in g.get_nodes() if n.get_name() == "f1"]
    assert labels == ['"we\\"ird\\\\name\\n[locked]"']
    (e,) = g.get_edges()
    np.testing.assert_allclose(_numbers(e.get_label()), [1e-7, -2.5, 3e6])


def test_to_dot_renders_with_dot(tmp_path):
    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not on the PATH (apt-get install graphviz)")
    out = tmp_path / "arm.svg"
    subprocess.run(["dot", "-Tsvg", "-o", str(out)], input=to_dot(load_urdf(ARM)), text=True,
                   check=True, timeout=60)
    svg = out.read_text()
    assert svg.count('class="node"') == 9 and svg.count('class="edge"') == 8


# -- python -m ninpos.show --------------------------------------------------------------

def _run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ninpos.show", *args], capture_output=True,
                          text=True, timeout=120, env=env)


def test_cli_prints_tree_and_renders(tmp_path):
    r = _run(str(ARM))
    assert r.returncode == 0, r.stderr
    assert r.stdout.rstrip("\n") == show_tree(load_urdf(ARM))
    assert r.stderr == ""
    src = tmp_path / "arm.dot"
    assert _run(str(ARM), "--dot", str(src)).returncode == 0
    assert src.read_text() == to_dot(load_urdf(ARM))
    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not on the PATH (apt-get install graphviz)")
    pdf = tmp_path / "arm.pdf"
    r = _run(str(ARM), "--dot", str(pdf))
    assert r.returncode == 0, r.stderr
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_cli_without_dot_and_bad_file(tmp_path):
    env = dict(os.environ, PATH=str(tmp_path))          # no dot on this PATH
    pdf = tmp_path / "arm.pdf"
    r = _run(str(ARM), "--dot", str(pdf), env=env)
    assert r.returncode == 1
    assert "Graphviz's 'dot' is not installed" in r.stderr and not pdf.exists()
    assert r.stdout.startswith("base\n")
    r = _run(str(tmp_path / "missing.urdf"))
    assert r.returncode == 1 and "cannot load" in r.stderr


# -- plot_frames --------------------------------------------------------------------------

@pytest.fixture
def plt():
    mpl = pytest.importorskip("matplotlib", reason="needs matplotlib "
                                                   "(pip install 'ninpos[test-peers]')")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    yield plt
    plt.close("all")


def _segments(ax):
    out = {}
    for line in ax.get_lines():
        xs, ys, zs = line.get_data_3d()
        out[line.get_label()] = (line.get_color(), np.array([xs, ys, zs]).T)
    return out


def _texts(ax):
    return [t.get_text().strip() for t in ax.texts]


def test_plot_frames_segments(plt):
    from matplotlib.colors import to_rgba

    base = Coordsys(WCS, T.translation([1.0, 2.0, 3.0]), name="base")
    turn = np.eye(4)
    turn[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]    # 90 degrees about z
    turn[:3, 3] = [0.0, 0.0, 1.0]
    tip = Coordsys(base, turn, name="tip")
    ax = plot_frames([tip], length=0.5)
    seg = _segments(ax)
    assert len(seg) == 3 * 3 + 2                       # WCS, base, tip; two links
    expected = {
        "WCS": ([0, 0, 0], np.eye(3)),
        "base": ([1, 2, 3], np.eye(3)),
        "tip": ([1, 2, 4], np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])),
    }
    for name, (o, R) in expected.items():
        for k, (axis, colour) in enumerate(zip("xyz", ("red", "green", "blue"), strict=True)):
            c, xyz = seg[f"_{axis} {name}"]
            assert to_rgba(c) == to_rgba(colour)
            np.testing.assert_allclose(xyz, [o, np.add(o, 0.5 * R[:, k])], atol=1e-12)
    np.testing.assert_allclose(seg["_link base"][1], [[0, 0, 0], [1, 2, 3]])
    np.testing.assert_allclose(seg["_link tip"][1], [[1, 2, 3], [1, 2, 4]])
    assert _texts(ax) == ["WCS", "tip"]                 # the root and the leaf
    assert _texts(plot_frames([tip], labels="all")) == ["WCS", "base", "tip"]
    assert list(plot_frames([tip], labels=False).texts) == []


def test_plot_frames_model_on_given_axes(plt):
    m = load_urdf(ARM)
    m.set_q(np.linspace(-0.7, 0.9, m.nq))
    m["wrist"].lock()
    m.set_q(np.zeros(m.nq))             # the locked wrist (and below) keep their cache
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    assert plot_frames(m, ax, length=0.05) is ax
    seg = _segments(ax)
    assert len(seg) == 3 * len(m) + len(m) - 1
    for name in m.names:
        pose = m[name].tf_to_WCS()                   # each frame's own walk
        for k, axis in enumerate("xyz"):
            np.testing.assert_allclose(seg[f"_{axis} {name}"][1],
                                       [pose[:3, 3], pose[:3, 3] + 0.05 * pose[:3, k]],
                                       atol=1e-12)
    with pytest.raises(ValueError, match="3-D axes"):
        plot_frames(m, fig.add_subplot(2, 2, 1))
    for bad in (0, -1.0, float("nan"), "1"):
        with pytest.raises(ValueError, match="length must be"):
            plot_frames(m, length=bad)


def test_plot_frames_refuses_frames_without_a_matrix_pose(plt):
    figures = plt.get_fignums()
    with pytest.raises(TypeError, match="not Offset3"):
        plot_frames([Coordsys(None, np.zeros(3), traits=ninpos.Offset3)])
    assert plt.get_fignums() == figures


def test_plot_frames_2d(plt):
    c = Coordsys(None, np.array([[0, -1, 2.0], [1, 0, 3.0], [0, 0, 1]]), name="p",
                 traits=ninpos.Rigid2)
    seg = _segments(plot_frames([c], length=1.0))
    np.testing.assert_allclose(seg["_x p"][1], [[2, 3, 0], [2, 4, 0]])
    np.testing.assert_allclose(seg["_z p"][1], [[2, 3, 0], [2, 3, 1]])


def _chain_with_twins():
    """world -> base (at the world's origin) -> base_link (there too) -> arm ->
    tool, and a camera beside the world: coinciding frames and two leaves."""
    fr = Frames()
    fr.add("base", "world")
    fr.add("base_link", "base")
    fr.add("arm", "base_link", T.translation([0.0, 0.0, 1.0]))
    fr.add("tool", "arm", T.translation([1.0, 0.0, 0.0]))
    fr.add("cam", "world", T.translation([0.0, 1.0, 0.0]))
    return fr


def test_plot_frames_groups_coinciding_frames_under_one_label(plt):
    fr = _chain_with_twins()
    ax = plot_frames(fr, labels="all")
    assert _texts(ax) == ["world, base, base_link", "arm", "tool", "cam"]
    where = {t.get_text().strip(): np.array(t.get_position_3d()) for t in ax.texts}
    for text in _texts(ax):
        first = text.split(", ")[0]
        np.testing.assert_allclose(where[text], fr[first].tf_to_WCS()[:3, 3], atol=1e-12)
    # Names asked for: only those, still one text where they coincide.
    assert _texts(plot_frames(fr, labels=["base_link", "world", "tool"])) == \
        ["world, base_link", "tool"]
    assert _texts(plot_frames(fr, labels=("arm",))) == ["arm"]
    assert _texts(plot_frames(fr, labels=np.array(["arm", "cam"]))) == ["arm", "cam"]
    # Frames apart by a little more than the tolerance are not one text.
    fr2 = Frames()
    fr2.add("a", "world", T.translation([0.0, 0.0, 1e-6]))
    assert _texts(plot_frames(fr2, labels="all")) == ["world", "a"]


def test_plot_frames_labels_leaves_by_default(plt):
    fr = _chain_with_twins()
    ax = plot_frames(fr)
    # The root's group (which holds the leaf-less base and base_link too) and
    # the two leaves; arm, inside the chain, has no text.
    assert _texts(ax) == ["world, base, base_link", "tool", "cam"]
    assert _texts(plot_frames(fr, labels="none")) == []
    # Leaves close together (a gripper's fingers) share one text: joined
    # while short, else their common start and a count.
    fr.add("grip_left", "tool", T.translation([0.0, 0.02, 0.0]))
    fr.add("grip_right", "tool", T.translation([0.0, -0.02, 0.0]))
    assert sorted(_texts(plot_frames(fr))) == ["cam", "grip_left, grip_right",
                                                "world, base, base_link"]
    assert {"grip_left", "grip_right"} < set(_texts(plot_frames(fr, labels="all")))
    fr.add("grip_left_fingertip_link", "grip_left", T.translation([0.0, 0.0, 0.02]))
    fr.add("grip_left_nail_link", "grip_left", T.translation([0.0, 0.0, -0.02]))
    assert "grip_* (3 frames)" in _texts(plot_frames(fr))     # and grip_right
    fr.add("nail", "grip_right", T.translation([0.0, 0.0, 0.02]))
    assert "grip_left_fingertip_link + 2 more" in _texts(plot_frames(fr))


def test_plot_frames_legend_and_ticks(plt):
    from matplotlib.colors import to_rgba

    ax = plot_frames(_chain_with_twins())
    leg = ax.get_legend()
    assert [t.get_text() for t in leg.get_texts()] == ["x axis", "y axis", "z axis"]
    assert [to_rgba(h.get_color()) for h in leg.legend_handles] == \
        [to_rgba(c) for c in ("red", "green", "blue")]
    for get_ticks, get_lim in ((ax.get_xticks, ax.get_xlim), (ax.get_yticks, ax.get_ylim),
                               (ax.get_zticks, ax.get_zlim)):
        lo, hi = get_lim()
        assert 2 <= sum(lo <= t <= hi for t in get_ticks()) <= 5
    assert plot_frames(_chain_with_twins(), legend=False).get_legend() is None


def test_plot_frames_bad_labels_draw_nothing(plt):
    fr = _chain_with_twins()
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    figures = plt.get_fignums()
    for bad, err, match in (("some", ValueError, "labels must be one of"),
                            (["tool", "nope"], ValueError, "no frame labelled 'nope'"),
                            (3, TypeError, "labels must be a str"),
                            ([1], TypeError, "frame labels are str")):
        with pytest.raises(err, match=match):
            plot_frames(fr, ax, labels=bad)
        with pytest.raises(err, match=match):
            plot_frames(fr, labels=bad)
    assert ax.get_lines() == [] and list(ax.texts) == [] and ax.get_legend() is None
    assert plt.get_fignums() == figures                 # no figure made either


def test_plot_frames_ur5_labels(plt):
    from ninpos.urdf import example_robots

    robots = example_robots()
    if robots is None:
        pytest.skip("needs example-robot-data (pip install 'ninpos[test-peers]')")
    ur5 = load_urdf(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    ur5.set_q([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    # world, base_link and base sit at one point, and so do ee_link and tool0.
    assert _texts(plot_frames(ur5)) == ["world, base_link, base", "ee_link, tool0"]
    assert len(_texts(plot_frames(ur5, labels="all"))) == len(ur5) - 3


def test_plot_frames_without_matplotlib():
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "import ninpos\n"
            "assert 'matplotlib.pyplot' not in sys.modules\n"
            "try:\n"
            "    ninpos.plot_frames(ninpos.Frames())\n"
            "except ImportError as e:\n"
            "    print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert 'pip install "ninpos[plot]"' in r.stdout


def test_import_ninpos_loads_no_extra():
    code = ("import sys, ninpos\n"
            "print(sorted(m for m in ('matplotlib', 'pydot') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "[]", r.stderr


def test_to_dot_of_a_model_names_the_joints():
    arm = ninpos.load_urdf(ninpos.__file__.replace("__init__.py", "data/arm.urdf"))
    dot = to_dot(arm)
    for j in arm.joints:
        assert f"joint: {j.name} ({j.type})" in dot
