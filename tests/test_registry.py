"""The registry under ``Frames`` and ``Model``: cost, hop limits, joint
values, and the world above a model (docs/design.md, "Named frames and
robot models"; threads are in ``test_registry_threads.py``).

Cost is tested as a ratio (n against 8n frames, in one test, best of five
CPU times), never as an absolute time: a linear call grows about 8x, a
quadratic one 64x.
"""

import gc
import pickle
import time

import numpy as np
import pytest

import ninpos
from ninpos import NO_HOP_LIMIT, Frames, HopLimitExceededError, load_urdf, transforms
from ninpos.errors import ExtrapolationError

ARM = ninpos.__file__.replace("__init__.py", "data/arm.urdf")


def random_tree(n, seed=0):
    rng = np.random.default_rng(seed)
    fr = Frames()
    names = ["world"]
    for i in range(1, n):
        fr.add(f"f{i}", names[rng.integers(0, i)], transforms.translation(rng.normal(size=3)))
        names.append(f"f{i}")
    return fr


def chain(n):
    fr = Frames()
    for i in range(1, n):
        fr.add(f"c{i}", "world" if i == 1 else f"c{i - 1}", transforms.translation([0.0, 0, 1]))
    return fr


def cost(fn):
    """CPU seconds of one run of ``fn``, the garbage collector paused (its
    passes depend on everything else the test process holds)."""
    gc.collect()
    gc.disable()
    try:
        t0 = time.process_time()
        fn()
        return time.process_time() - t0
    finally:
        gc.enable()


SMALL, LARGE = 2000, 16000


def growth(run, rounds=5):
    """Cost at ``LARGE`` frames over cost at ``SMALL`` (8x the frames): the
    best of ``rounds`` of each, the two sizes taking turns, so that a busy
    moment of the machine weighs on both."""
    best = {SMALL: float("inf"), LARGE: float("inf")}
    for _ in range(rounds):
        for n in (SMALL, LARGE):
            best[n] = min(best[n], run(n))
    return best[LARGE] / best[SMALL]


@pytest.mark.parametrize("what", ["show_tree", "to_dot", "str", "pickle", "remove_all"])
def test_whole_tree_calls_are_linear(what):
    trees = {n: random_tree(n) for n in (SMALL, LARGE)}

    def run(n):
        fr = trees[n]
        if what == "show_tree":
            return cost(lambda: ninpos.show_tree(fr))
        if what == "to_dot":
            return cost(lambda: ninpos.to_dot(fr))
        if what == "str":
            return cost(lambda: str(fr))
        if what == "pickle":
            return cost(lambda: pickle.loads(pickle.dumps(fr)))
        g = random_tree(n)
        leaves_first = list(reversed(g.names[1:]))      # children before parents
        return cost(lambda: [g.remove(x) for x in leaves_first])
    ratio = growth(run)
    # Linear is ~8x (a little more as the larger tree leaves the caches),
    # quadratic 64x.
    assert ratio < 24.0, f"{what}: 8x the frames cost {ratio:.1f}x (linear: ~8x)"


@pytest.mark.parametrize("what", ["getitem", "contains", "parent_of", "children_of",
                                  "name_of"])
def test_per_frame_calls_do_not_grow(what):
    """The same number of calls (on the same kind of frames: 2000 drawn at
    random) costs about the same in a tree of 8x the frames: O(1), or
    O(children) for children_of, not O(n)."""
    trees = {n: random_tree(n) for n in (SMALL, LARGE)}
    rng = np.random.default_rng(1)
    picked = {n: [f"f{i}" for i in rng.integers(1, n, 2000)] for n in trees}

    def run(n):
        fr, names = trees[n], picked[n]
        handles = [fr[x] for x in names]
        calls = {"getitem": lambda: [fr[x] for x in names],
                 "contains": lambda: [x in fr for x in names],
                 "parent_of": lambda: [fr.parent_of(x) for x in names],
                 "children_of": lambda: [fr.children_of(x) for x in names],
                 "name_of": lambda: [fr.name_of(cs) for cs in handles]}
        return cost(lambda: [calls[what]() for _ in range(5)])
    ratio = growth(run)
    # O(1) is ~1x (a little more as the larger tree leaves the caches), O(n) 8x.
    assert ratio < 4.0, f"{what}: the same calls on 8x the frames cost {ratio:.1f}x"


def test_deep_chain_shows_pickles_and_poses():
    fr = chain(150_000)
    poses = fr.poses()
    np.testing.assert_array_equal(poses[-1][:3, 3], [0.0, 0.0, 149_999.0])
    text = str(fr)
    assert text.count("\n") == len(fr) - 1
    back = pickle.loads(pickle.dumps(fr))
    assert back.names == fr.names
    np.testing.assert_array_equal(back.poses(), poses)
    assert fr.parent_of("c149999") == "c149998"
    assert fr.children_of("c5") == ["c6"]


# -- hop limits ------------------------------------------------------------------------


def test_hop_limits_of_lookups():
    fr = chain(2001)
    assert not fr.can_lookup("world", "c2000")              # default limit 1024
    with pytest.raises(HopLimitExceededError):
        fr.lookup("world", "c2000")
    assert fr.can_lookup("world", "c2000", hop_limit=2000)
    assert not fr.can_lookup("world", "c2000", hop_limit=1999)
    np.testing.assert_array_equal(fr.lookup("world", "c2000", hop_limit=NO_HOP_LIMIT).tf[:3, 3],
                                  [0, 0, 2000.0])
    with pytest.raises(TypeError):
        fr.lookup("world", "c2000", hop_limit=2.5)
    with pytest.raises(ValueError):
        fr.lookup("world", "c2000", hop_limit=-1)


def test_hop_limits_of_poses():
    fr = chain(50)
    fr["c10"].lock()
    np.testing.assert_array_equal(fr.poses(), fr.poses(hop_limit=NO_HOP_LIMIT))
    # c49 walks 39 hops to the lock at c10
    fr.poses(hop_limit=39)
    with pytest.raises(HopLimitExceededError):
        fr.poses(hop_limit=38)
    with pytest.raises(HopLimitExceededError):
        fr.poses(names=["c49"], hop_limit=38)
    np.testing.assert_array_equal(fr.poses(names=["c12"], hop_limit=2), fr.poses()[[12]])
    for k in range(1, 50):
        fr[f"c{k}"].set_tf(fr[f"c{k}"].tf, stamp=1.0)
    fr.poses(stamp=1.0, hop_limit=49)                   # stamped walks ignore locks
    with pytest.raises(HopLimitExceededError):
        fr.poses(stamp=1.0, hop_limit=48)


def test_no_hop_limit_is_one_value():
    import ctypes

    assert NO_HOP_LIMIT == 2 ** (8 * ctypes.sizeof(ctypes.c_long) - 1) - 1


# -- joint values ------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [True, "0.5", b"1", np.datetime64("2020-01-01"), 1j,
                                 np.array([1 + 0j] * 5), np.array([True] * 5),
                                 np.array(["1"] * 5), np.array([None] * 5, dtype=object),
                                 np.array([1.0] * 5, dtype=np.longdouble)],
                         ids=repr)
def test_joint_values_are_real_numbers(bad):
    arm = load_urdf(ARM)
    arm.set_q(np.full(arm.nq, 0.1))
    before, q = arm.poses(), arm.q
    with pytest.raises(TypeError):
        arm.set_q(bad if isinstance(bad, np.ndarray) else [bad] * arm.nq)
    with pytest.raises(TypeError):
        arm.set_joint("pan", bad if not isinstance(bad, np.ndarray) else bad[0])
    with pytest.raises(TypeError):
        arm.poses(bad if isinstance(bad, np.ndarray) else [bad] * arm.nq)
    np.testing.assert_array_equal(arm.poses(), before)
    np.testing.assert_array_equal(arm.q, q)


def test_joint_values_accept_ints_and_numpy_scalars():
    arm = load_urdf(ARM)
    arm.set_q([0, 1, 0, 1, 0])
    arm.set_joint("pan", np.float32(0.25))
    arm.set_joint("shoulder", np.int64(1))
    np.testing.assert_allclose(arm.q[:2], [0.25, 1.0])


def test_set_q_with_a_mapping_points_to_set_joints():
    arm = load_urdf(ARM)
    with pytest.raises(TypeError, match="set_joints"):
        arm.set_q({"pan": 0.1})


def test_a_non_finite_mimic_transform_changes_nothing():
    src = open(ARM).read().replace('multiplier="-1"', 'multiplier="1e300"')
    assert "1e300" in src
    arm = load_urdf(src)
    arm.set_q(np.zeros(arm.nq))
    before, q = arm.poses(), arm.q
    grip = arm.joint_names.index("grip")
    bad = np.zeros(arm.nq)
    bad[grip] = 1e10            # 1e300 * 1e10 overflows
    with pytest.raises(ValueError, match="not finite"):
        arm.set_q(bad)
    with pytest.raises(ValueError, match="not finite"):
        arm.set_q(bad, stamp=1.0)
    np.testing.assert_array_equal(arm.poses(), before)
    np.testing.assert_array_equal(arm.q, q)
    assert all(arm[x].history()[0].size == 0 for x in arm.names)


# -- stamps and the present ----------------------------------------------------------------


def test_set_q_at_an_older_stamp_keeps_the_present():
    arm = load_urdf(ARM)
    q1, q0 = np.full(arm.nq, 0.3), np.full(arm.nq, -0.2)
    arm.set_q(q1, stamp=10.0)
    present = arm.poses()
    arm.set_q(q0, stamp=9.0)
    np.testing.assert_array_equal(arm.poses(), present)
    np.testing.assert_array_equal(arm.q, q1)
    np.testing.assert_allclose(arm.poses(stamp=9.0), arm.poses(q0), atol=1e-12)
    arm.set_q(q0, stamp=11.0)
    np.testing.assert_array_equal(arm.q, q0)
    np.testing.assert_allclose(arm.poses(), arm.poses(q0), atol=1e-12)


def test_set_joints_with_a_stamp_records_only_named_joints():
    arm = load_urdf(ARM)
    arm.set_q(np.zeros(arm.nq), stamp=1.0)
    arm.set_joints({"pan": 0.5}, stamp=2.0)
    pan_link = next(j.child for j in arm.joints if j.name == "pan")
    other = next(j.child for j in arm.joints if j.name == "shoulder")
    assert list(arm[pan_link].history()[0]) == [1.0, 2.0]
    assert list(arm[other].history()[0]) == [1.0]
    assert arm.q[arm.joint_names.index("pan")] == 0.5
    with pytest.raises(ExtrapolationError):
        arm.lookup(arm.root, other, stamp=2.0)
    arm.set_joint("shoulder", 0.25, stamp=3.0)
    assert list(arm[other].history()[0]) == [1.0, 3.0]


def test_frames_set_is_one_step_and_rejections_change_nothing():
    fr = Frames()
    fr.add("a", "world", transforms.translation([1.0, 0, 0]))
    fr.add("b", "a", transforms.translation([0, 1.0, 0]))
    fr.set("c", "b", np.eye(4), stamp=1.0)
    names, poses = fr.names, fr.poses()
    for args, kw, err in [(("a", "c", np.eye(4)), {}, ValueError),          # a cycle
                          (("world", "a", np.eye(4)), {}, ValueError),      # the root
                          (("c", "a", np.eye(4) * 2), {}, ValueError),      # not rigid
                          (("c", "a", np.eye(4)), {"stamp": np.nan}, ValueError),
                          (("c", "a", np.eye(4)), {"stamp": [1.0]}, TypeError),
                          ((1, "a", np.eye(4)), {}, TypeError)]:
        with pytest.raises(err):
            fr.set(*args, **kw)
        assert fr.names == names
        np.testing.assert_array_equal(fr.poses(), poses)
        assert fr.parent_of("c") == "b"
        assert list(fr["c"].history()[0]) == [1.0]


def test_direct_reparenting_is_seen():
    fr = Frames()
    fr.add("a", "world", transforms.translation([1.0, 0, 0]))
    fr.add("b", "world", transforms.translation([0, 2.0, 0]))
    fr.add("c", "a")
    fr["c"].set_parent(fr["b"])
    assert fr.parent_of("c") == "b"
    assert fr.children_of("a") == [] and fr.children_of("b") == ["c"]
    np.testing.assert_array_equal(fr.poses()[fr.names.index("c")], fr["c"].tf_to_WCS())
    fr["a"].set_parent(fr["c"])             # a now after its parent: order changes
    assert fr.names == ["world", "b", "c", "a"]
    with pytest.raises(ValueError, match="children"):
        fr.remove("c")


def test_remove_keeps_order_and_compacts():
    fr = Frames()
    for i in range(100):
        fr.add(f"x{i}", "world")
    for i in range(0, 100, 2):
        fr.remove(f"x{i}")
    for i in range(100, 140):
        fr.add(f"x{i}", "x1")
    for i in range(3, 60, 2):
        fr.remove(f"x{i}")
    names = fr.names
    assert names == ["world", "x1"] + [f"x{i}" for i in range(61, 100, 2)] + \
        [f"x{i}" for i in range(100, 140)]
    assert len(fr) == len(names)
    assert fr.children_of("x1") == [f"x{i}" for i in range(100, 140)]
    for k, name in enumerate(names):
        np.testing.assert_array_equal(fr.poses()[k], fr[name].tf_to_WCS())


def test_the_world_above_a_model():
    arm = load_urdf(ARM)
    arm.set(arm.root, "odom", transforms.translation([1.0, 0, 0]))
    arm.set("odom", "map", transforms.translation([0, 2.0, 0]))
    assert arm.names[:3] == ["map", "odom", arm.root]
    assert arm.parent_of(arm.root) == "odom"
    assert not arm.is_connected("map")
    np.testing.assert_allclose(arm.poses()[arm.names.index(arm.root)][:3, 3], [1.0, 2.0, 0])
    # unknown parents hang from the model's own parent (the world), not the root link
    assert arm["map"].parent.is_wcs


@pytest.mark.slow
def test_poses_of_many_configurations_answer_ctrl_c(sigint):
    """poses(Q) looks at Ctrl-C between chunks of configurations: the
    KeyboardInterrupt comes from inside the call (its traceback passes
    through ninpos/_registry.pyx) and the model is unchanged.  About 1 GB of
    output: in the slow tier."""
    import _thread
    import threading
    import traceback

    arm = load_urdf(ARM)
    arm.set_q(np.full(arm.nq, 0.2))
    before, q = arm.poses(), arm.q
    Q = np.zeros((900_000, arm.nq))
    timer = threading.Timer(0.05, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            arm.poses(Q)
    finally:
        timer.cancel()
    files = [f.filename for f in traceback.extract_tb(info.tb)]
    assert any(f.endswith("_registry.pyx") for f in files), files
    np.testing.assert_array_equal(arm.poses(), before)
    np.testing.assert_array_equal(arm.q, q)


def test_hop_limits_of_series():
    fr = chain(1101)
    for k in (1, 1100):
        fr[f"c{k}"].set_tf(fr[f"c{k}"].tf, stamp=0.0)
        fr[f"c{k}"].set_tf(fr[f"c{k}"].tf, stamp=1.0)
    stamps = np.array([0.25, 0.5])
    with pytest.raises(HopLimitExceededError):          # default limit 1024
        fr.lookup_series("world", "c1100", stamps)
    with pytest.raises(HopLimitExceededError):
        ninpos.tf_series(fr["c1100"], fr["world"], stamps)
    got = fr.lookup_series("world", "c1100", stamps, hop_limit=1100)
    np.testing.assert_array_equal(got[:, :3, 3], [[0, 0, 1100.0]] * 2)
    np.testing.assert_array_equal(
        ninpos.tf_series(fr["c1100"], fr["world"], stamps, hop_limit=NO_HOP_LIMIT), got)
    with pytest.raises(HopLimitExceededError):
        fr.lookup_series("world", "c1100", stamps, hop_limit=1099)


def heap_reference(parents):
    """Earliest-first topological order, by heapq (the independent oracle)."""
    import heapq

    kids = {}
    for i, p in enumerate(parents):
        kids.setdefault(p, []).append(i)
    ready = list(kids.get(-1, ()))
    heapq.heapify(ready)
    out = []
    while ready:
        i = heapq.heappop(ready)
        out.append(i)
        for c in kids.get(i, ()):
            heapq.heappush(ready, c)
    return out


@pytest.mark.parametrize("seed", range(20))
def test_parents_first_is_the_earliest_topological_order(seed):
    from ninpos import _registry

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 40))
    parents = [int(rng.integers(-1, n)) if rng.random() < 0.9 else -1 for _ in range(n)]
    assert _registry.parents_first(parents) == heap_reference(parents)
    with pytest.raises(ValueError, match=r"parents\[0\]"):
        _registry.parents_first([n + 1] + parents)


def test_reparented_frames_and_urdf_links_share_the_order():
    """A registry whose frames were re-parented under later ones walks them
    in the order ``parents_first`` gives (the one a URDF's links take)."""
    from ninpos import _registry

    fr = Frames()
    for name in "abcdef":
        fr.add(name, "world")
    fr.set("a", "e", np.eye(4))
    fr.set("b", "a", np.eye(4))
    fr.set("c", "f", np.eye(4))
    reg = ["world", *"abcdef"]
    parents = [-1] + [reg.index(fr.parent_of(n)) for n in "abcdef"]
    assert fr.names == [reg[i] for i in _registry.parents_first(parents)]
