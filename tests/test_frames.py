"""Named frames: ``Frames`` (docs/design.md, "Named frames and robot models").

The registry is checked against a plain-NumPy model of named frames (a dict
of names to parent names and local 4x4s), driven by hypothesis; ``poses()``
is checked against ``tf_to_WCS`` per frame, also with locks and after
re-parenting; connectivity, errors (and that a rejected call changes nothing),
pickling and deep trees have their own tests.
"""

import copy
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ninpos
from ninpos import (
    WCS,
    Bridge,
    ConnectivityError,
    Coordsys,
    Frames,
    Offset3,
    Rigid2,
    mapCS,
    transforms,
)

from helpers import planar, rigid


def assert_pose(got, want):
    """Equal to rounding: the pass composes top-down, ``(A @ B) @ C``, where a
    walk accumulates bottom-up, ``A @ (B @ C)``."""
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def world_np(model, name):
    """World pose in the NumPy model: product of local 4x4s up to the root."""
    m = np.eye(4)
    while model[name][0] is not None:
        parent, local = model[name]
        m = local @ m
        name = parent
    return m


def ancestors(fr, name):
    """``name`` and its ancestors' names, up to the root."""
    out = [name]
    while fr.parent_of(out[-1]) is not None:
        out.append(fr.parent_of(out[-1]))
    return out


def topological(names, parent_of):
    """True when every frame comes after its parent."""
    seen = set()
    for n in names:
        p = parent_of(n)
        if p is not None and p not in seen:
            return False
        seen.add(n)
    return True


def test_add_lookup_and_names():
    fr = Frames()
    assert fr["world"].is_wcs and fr.root == "world" and len(fr) == 1
    base = fr.add("base", "world", transforms.translation([1.0, 0.0, 0.0]))
    tool = fr.add("tool", "base", transforms.translation([0.0, 2.0, 0.0]))
    cam = fr.add("cam", "world")
    assert isinstance(base, Coordsys) and base.name == "base"
    assert fr["tool"] == tool and fr["tool"] == fr["tool"]
    np.testing.assert_array_equal(cam.tf, np.eye(4))
    assert fr.names == ["world", "base", "tool", "cam"] == list(fr)
    assert "tool" in fr and "nope" not in fr and 3 not in fr
    assert fr.name_of(tool.linked_copy()) == "tool" and fr.name_of(WCS) == "world"
    assert fr.parent_of("tool") == "base" and fr.parent_of("world") is None
    assert fr.children_of("world") == ["base", "cam"]
    t = fr.lookup("cam", "tool")         # tf2 order: target, source
    np.testing.assert_allclose(t.tf, mapCS(tool, cam).tf)
    assert t.src == tool and t.dst == cam
    with pytest.raises(KeyError, match="nope"):
        fr["nope"]
    with pytest.raises(KeyError):
        fr.name_of(Coordsys(WCS, np.eye(4)))


def test_add_errors_change_nothing():
    fr = Frames()
    fr.add("a", "world")
    with pytest.raises(ValueError, match="already exists"):
        fr.add("a", "world")
    with pytest.raises(KeyError, match="zzz"):
        fr.add("b", "zzz")
    with pytest.raises(ValueError):
        fr.add("b", "a", np.ones((4, 4)))
    with pytest.raises(TypeError):
        fr.add(3, "a")
    assert fr.names == ["world", "a"]


def test_set_creates_moves_and_reparents():
    rng = np.random.default_rng(1)
    fr = Frames()
    t1, t2, t3 = rigid(rng), rigid(rng), rigid(rng)
    a = fr.set("a", "world", t1)
    b = fr.set("b", "a", t2)
    np.testing.assert_array_equal(b.tf, t2)
    assert fr.set("b", "a", t3) == b            # moves the same node
    np.testing.assert_array_equal(b.tf, t3)
    fr.set("b", "world", t2)                    # re-parents; world pose not kept
    assert fr.parent_of("b") == "world" and b.parent == WCS
    np.testing.assert_allclose(b.tf_to_WCS(), t2)
    assert fr.names == ["world", "a", "b"]
    # a cycle, the root as child, self-parenting and a bad tf change nothing
    fr.set("b", "a", t3)
    with pytest.raises(ValueError, match="cycle"):
        fr.set("a", "b", t1)
    with pytest.raises(ValueError, match="root"):
        fr.set("world", "a", t1)
    with pytest.raises(ValueError, match="own parent"):
        fr.set("a", "a", t1)
    with pytest.raises(ValueError):
        fr.set("b", "new_parent", np.full((4, 4), np.nan))
    assert "new_parent" not in fr
    assert fr.parent_of("a") == "world" and fr.parent_of("b") == "a"
    np.testing.assert_array_equal(a.tf, t1)
    np.testing.assert_array_equal(b.tf, t3)


def test_unconnected_frames_and_connectivity_error():
    rng = np.random.default_rng(2)
    fr = Frames()
    fr.add("base", "world", rigid(rng))
    fr.set("cam", "mount", rigid(rng))     # "mount" is unknown: unconnected
    lens = fr.set("lens", "cam", rigid(rng))
    assert "mount" in fr and not fr.is_connected("mount") and fr.is_connected("cam")
    assert fr.parent_of("mount") == "world"
    assert issubclass(ConnectivityError, LookupError)
    for target, source in [("world", "cam"), ("base", "lens"), ("lens", "world"),
                           ("world", "mount"), ("mount", "base")]:
        with pytest.raises(ConnectivityError, match="mount"):
            fr.lookup(target, source)
    # inside the unconnected subtree, lookups work
    np.testing.assert_allclose(fr.lookup("mount", "lens").tf, mapCS(lens, fr["mount"]).tf)
    np.testing.assert_allclose(fr.lookup("cam", "lens").tf, lens.tf)
    # the frame becomes connected when it is set (or added)
    m = rigid(rng)
    fr.set("mount", "base", m)
    assert fr.is_connected("mount") and fr.parent_of("mount") == "base"
    np.testing.assert_allclose(fr.lookup("world", "lens").tf, lens.tf_to_WCS(), atol=1e-12)
    fr.set("x", "floating", rigid(rng))
    fr.add("floating", "cam", m)            # add connects an unconnected name
    assert fr.is_connected("floating") and fr.parent_of("floating") == "cam"
    np.testing.assert_array_equal(fr["floating"].tf, m)
    fr.lookup("world", "x")
    with pytest.raises(ValueError, match="already exists"):
        fr.add("floating", "world")


def test_remove():
    fr = Frames()
    a = fr.add("a", "world", transforms.translation([1.0, 2.0, 3.0]))
    fr.add("b", "a")
    with pytest.raises(ValueError, match="children"):
        fr.remove("a")
    with pytest.raises(ValueError, match="root"):
        fr.remove("world")
    with pytest.raises(KeyError):
        fr.remove("zzz")
    assert fr.names == ["world", "a", "b"]
    fr.remove("b")
    fr.remove("a")
    assert fr.names == ["world"] and len(fr) == 1
    np.testing.assert_array_equal(a.tf_to_WCS()[:3, 3], [1.0, 2.0, 3.0])  # handle still valid
    with pytest.raises(KeyError):
        fr.name_of(a)


def test_poses_equal_walks_with_locks_and_after_reparenting():
    rng = np.random.default_rng(3)
    fr = Frames()
    names = ["world"]
    for i in range(200):
        name = f"f{i}"
        fr.add(name, names[rng.integers(len(names))], rigid(rng))
        names.append(name)

    def check():
        p = fr.poses()
        assert p.shape == (len(fr), 4, 4)
        assert topological(fr.names, fr.parent_of)
        for k, name in enumerate(fr.names):
            assert_pose(p[k], fr[name].tf_to_WCS(hop_limit=10_000))

    check()
    locked = [fr[f"f{i}"] for i in rng.choice(200, 20, replace=False)]
    for cs in locked:
        cs.lock()
    for i in rng.choice(200, 50, replace=False):
        fr[f"f{i}"].tf = rigid(rng)          # moves under locks: caches answer
    check()
    # re-parent through the registry and behind its back (Coordsys.set_parent)
    fr.set("f5", "f150" if fr.parent_of("f150") != "f5" else "world", rigid(rng))
    leaf = [n for n in fr.names if not fr.children_of(n) and "f7" not in ancestors(fr, n)][-1]
    fr["f7"].set_parent(fr[leaf])
    assert fr.parent_of("f7") == leaf
    check()
    for cs in locked:
        cs.unlock()
    check()
    sel = ["f3", "f1", "world", "f3"]
    assert_pose(fr.poses(names=sel), np.stack([fr[n].tf_to_WCS(hop_limit=10_000) for n in sel]))


def test_poses_arguments():
    fr = Frames()
    fr.add("a", "world", transforms.translation([1.0, 0.0, 0.0]))
    out = np.empty((2, 4, 4))
    assert fr.poses(out=out) is out
    np.testing.assert_array_equal(out[1][:3, 3], [1.0, 0.0, 0.0])
    sub = np.empty((1, 4, 4))
    assert fr.poses(names=["a"], out=sub) is sub
    for bad in (np.empty((3, 4, 4)), np.empty((2, 4, 4), np.float32), np.empty((2, 4, 4, 1)),
                np.empty((4, 4, 2)).transpose(2, 0, 1)):
        with pytest.raises(ValueError, match="out"):
            fr.poses(out=bad)
    with pytest.raises(TypeError):
        fr.poses(out=[[0.0]])
    with pytest.raises(KeyError, match="b"):
        fr.poses(names=["a", "b"])
    with pytest.raises(TypeError):
        fr.poses(names="a")
    with pytest.raises(TypeError):
        fr.poses(["a"])          # names is keyword-only


@pytest.mark.parametrize("traits, make", [(Rigid2, planar),
                                          (Offset3, lambda rng: rng.normal(size=3))])
def test_poses_other_traits(traits, make):
    rng = np.random.default_rng(4)
    fr = Frames("map", traits=traits)
    names = ["map"]
    for i in range(30):
        fr.add(f"f{i}", names[rng.integers(len(names))], make(rng))
        names.append(f"f{i}")
    p = fr.poses()
    assert p.shape == (31,) + traits.tf_shape
    for k, name in enumerate(fr.names):
        np.testing.assert_allclose(p[k], fr[name].tf_to_WCS(), atol=1e-12)


def test_frames_are_ordinary_coordsys():
    rng = np.random.default_rng(5)
    fr = Frames()
    a = fr.add("a", "world", rigid(rng))
    b = fr.add("b", "a", rigid(rng))
    br = Bridge(b, WCS)
    a.tf = rigid(rng)
    np.testing.assert_allclose(br.tf, b.tf_to_WCS())
    p = b.point([1.0, 2.0, 3.0])
    np.testing.assert_allclose(p.q_in(WCS), b.tf_to_WCS()[:3, :3] @ [1, 2, 3]
                               + b.tf_to_WCS()[:3, 3])
    with a:
        a.tf = rigid(rng)
        assert_pose(fr.poses()[2], b.tf_to_WCS())
    assert not a.locked


def test_pickle_and_deepcopy_keep_names_structure_and_locks():
    rng = np.random.default_rng(6)
    fr = Frames()
    fr.add("a", "world", rigid(rng))
    fr.add("b", "a", rigid(rng))
    fr.set("c", "loose", rigid(rng))
    fr["a"].lock()
    fr["a"].tf = rigid(rng)
    for g in (pickle.loads(pickle.dumps(fr)), copy.deepcopy(fr)):
        assert g.names == fr.names and not g.is_connected("loose")
        np.testing.assert_array_equal(g.poses(), fr.poses())
        assert g["a"].locked and g["a"] != fr["a"]
        assert g.parent_of("b") == "a" and g["b"].parent == g["a"]
        g["a"].unlock()
        g["a"].tf = np.eye(4)
        assert not np.array_equal(g.poses(), fr.poses())
        with pytest.raises(ConnectivityError):
            g.lookup("world", "c")


def test_pickle_under_an_outside_parent():
    rng = np.random.default_rng(7)
    outside = Coordsys(Coordsys(WCS, rigid(rng)), rigid(rng))
    fr = Frames()
    fr.add("a", "world", rigid(rng))
    fr["a"].set_parent(outside)            # behind the registry: a root of the order
    fr.add("b", "a", rigid(rng))
    assert fr.parent_of("a") is None
    g = pickle.loads(pickle.dumps(fr))
    np.testing.assert_array_equal(g.poses(), fr.poses())
    assert_pose(g.poses()[1], fr["a"].tf_to_WCS())


def test_deep_chain_no_recursion():
    n = 150_000
    fr = Frames()
    step = transforms.translation([1e-3, 0.0, 0.0])
    prev = "world"
    for i in range(n):
        fr.add(f"f{i}", prev, step)
        prev = f"f{i}"
    p = fr.poses()
    assert p.shape == (n + 1, 4, 4)
    np.testing.assert_allclose(p[-1][:3, 3], [n * 1e-3, 0.0, 0.0], rtol=1e-9)
    np.testing.assert_allclose(p[-1], fr[prev].tf_to_WCS(hop_limit=n), rtol=1e-9, atol=1e-9)
    assert fr.names[-1] == prev
    # lookup is mapCS: the hop limit holds on long paths, short ones are found
    with pytest.raises(ninpos.HopLimitExceededError):
        fr.lookup("world", prev)
    np.testing.assert_allclose(fr.lookup("f100000", "f100010").tf[:3, 3], [0.01, 0.0, 0.0],
                               atol=1e-12)
    g = pickle.loads(pickle.dumps(fr))
    np.testing.assert_array_equal(g.poses()[-1], p[-1])
    del g, fr


def test_random_tree_1e5():
    rng = np.random.default_rng(8)
    n = 100_000
    parents = [int(rng.integers(i)) if i else -1 for i in range(n)]
    tfs = np.tile(np.eye(4), (n, 1, 1))
    tfs[:, :3, 3] = rng.normal(size=(n, 3))
    fr = Frames()
    names = ["world"] + [f"f{i}" for i in range(n)]
    for i in range(n):
        fr.add(names[i + 1], names[parents[i] + 1], tfs[i])
    p = fr.poses()
    # reference: translations only, so the world pose is a sum along the path
    world = np.zeros((n, 3))
    for i in range(n):
        world[i] = tfs[i, :3, 3] + (world[parents[i]] if parents[i] >= 0 else 0.0)
    at = {name: k for k, name in enumerate(fr.names)}
    got = p[[at[f"f{i}"] for i in range(n)], :3, 3]
    np.testing.assert_allclose(got, world, atol=1e-9)


# -- model-based: random operations against a NumPy model of named frames --------------

names_st = st.sampled_from([f"n{i}" for i in range(8)])
ops = st.lists(
    st.tuples(st.sampled_from(["add", "set", "move", "remove", "lock", "unlock"]),
              names_st, st.sampled_from(["world"] + [f"n{i}" for i in range(8)]),
              st.integers(0, 2**32 - 1)),
    max_size=40)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ops)
def test_against_numpy_model(steps):
    fr = Frames()
    model = {"world": (None, np.eye(4))}       # name -> (parent, local)
    unconnected = set()
    locked = {}                                # name -> cached world pose

    def descendant(a, b):                      # is b below (or equal to) a in the model?
        while b is not None:
            if b == a:
                return True
            b = model[b][0]
        return False

    for op, name, parent, seed in steps:
        tf = rigid(np.random.default_rng(seed))
        if op == "add":
            if name in model and name not in unconnected or parent not in model \
                    or (name in unconnected and descendant(name, parent)):
                with pytest.raises((ValueError, KeyError)):
                    fr.add(name, parent, tf)
                continue
            fr.add(name, parent, tf)
            model[name] = (parent, tf)
            unconnected.discard(name)
        elif op == "set":
            if name == parent or (name in model and parent in model and descendant(name, parent)):
                with pytest.raises(ValueError):
                    fr.set(name, parent, tf)
                continue
            fr.set(name, parent, tf)
            if parent not in model:
                model[parent] = ("world", np.eye(4))
                unconnected.add(parent)
            model[name] = (parent, tf)
            unconnected.discard(name)
        elif op == "move" and name in model:
            fr[name].tf = tf
            model[name] = (model[name][0], tf)
        elif op == "remove" and name in model:
            if any(p == name for p, _ in model.values()):
                with pytest.raises(ValueError):
                    fr.remove(name)
                continue
            fr.remove(name)
            del model[name]
            unconnected.discard(name)
            locked.pop(name, None)
        elif op == "lock" and name in model and name not in locked:
            locked[name] = None
            fr[name].lock()
        elif op == "unlock" and name in model:
            locked.pop(name, None)
            fr[name].unlock()

        # check everything against the model
        assert set(fr.names) == set(model) and len(fr) == len(model)
        assert fr.names[0] == "world"
        for n in model:
            assert fr.parent_of(n) == model[n][0]
            assert fr.is_connected(n) == (n not in unconnected)
        assert topological(fr.names, lambda n: model[n][0])
        p = fr.poses()
        for k, n in enumerate(fr.names):
            assert_pose(p[k], fr[n].tf_to_WCS())
            if not any(fr[a].locked for a in ancestors(fr, n) if a != "world"):
                np.testing.assert_allclose(p[k], world_np(model, n), atol=1e-9)


def test_exported():
    assert ninpos.Frames is Frames and ninpos.ConnectivityError is ConnectivityError
    assert "Frames" in ninpos.__all__ and "ConnectivityError" in ninpos.__all__


def test_poses_while_another_thread_moves_and_reparents():
    """What a pass reads is copied under the GIL (docs/design.md, "Threading
    contract"): poses() in one thread while another moves, re-parents, adds
    and removes frames never crashes and returns rigid poses."""
    import threading

    rng = np.random.default_rng(9)
    fr = Frames()
    for i in range(300):
        fr.add(f"f{i}", "world" if i == 0 else f"f{rng.integers(i)}", rigid(rng))
    stop = threading.Event()
    barrier = threading.Barrier(2)
    errors = []

    def mutate():
        r = np.random.default_rng(10)
        barrier.wait()
        k = 0
        while not stop.is_set():
            i = int(r.integers(1, 300))
            fr[f"f{i}"].tf = rigid(r)
            try:
                fr.set(f"f{i}", f"f{r.integers(i)}", rigid(r))
            except ValueError:
                pass
            fr.add(f"x{k}", "world")
            fr.remove(f"x{k}")
            k += 1

    def read():
        barrier.wait()
        try:
            for _ in range(200):
                p = fr.poses()
                r = p[:, :3, :3]
                assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3), atol=1e-9)
        except Exception as exc:  # noqa: BLE001  (reported below)
            errors.append(exc)
        finally:
            stop.set()

    threads = [threading.Thread(target=mutate), threading.Thread(target=read)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    p = fr.poses()
    for k, name in enumerate(fr.names):
        assert_pose(p[k], fr[name].tf_to_WCS(hop_limit=10_000))
