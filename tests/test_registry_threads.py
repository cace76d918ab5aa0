"""The named layer under threads: ``Frames`` and ``Model`` calls are atomic
(docs/threading.md, "Registries").

Each scenario runs in a fresh interpreter, with and without ``python -O``
(memory safety must never rest on ``assert``), its workers started together
on a ``threading.Barrier``.  While they race, every result is checked
against the answers some serial order gives; after they stop, the registry
is checked against itself: ``len``, ``names``, ``poses()``, ``str()``,
``parent_of`` and each frame's own ``tf_to_WCS()`` agree.  A crash, a heap
error or an exception from inside ninpos fails the scenario.
"""

import subprocess
import sys
import textwrap

import pytest

from ninpos.urdf import example_robots

PRELUDE = textwrap.dedent('''
    import sys, threading, time
    import numpy as np
    import ninpos
    from ninpos import Frames, load_urdf, transforms
    from ninpos.urdf import example_robots

    DURATION = 0.5

    def race(*workers):
        barrier = threading.Barrier(len(workers))
        stop = threading.Event()
        errors = []
        def wrap(fn):
            def run():
                barrier.wait()
                try:
                    fn(stop)
                except BaseException as exc:
                    errors.append(exc)
                    stop.set()
            return run
        threads = [threading.Thread(target=wrap(w)) for w in workers]
        for t in threads:
            t.start()
        time.sleep(DURATION)
        stop.set()
        for t in threads:
            t.join(60)
            if t.is_alive():
                raise SystemExit("a worker hung")
        if errors:
            raise errors[0]

    def consistent(fr):
        """len, names, poses(), str(), parent_of and the walks agree."""
        names = fr.names
        if len(names) != len(fr) or len(set(names)) != len(names):
            raise SystemExit(f"len {len(fr)} but names {len(names)}")
        poses = fr.poses()
        if poses.shape[0] != len(names):
            raise SystemExit(f"poses {poses.shape} for {len(names)} frames")
        lines = str(fr).splitlines()
        if len(lines) != len(names):
            raise SystemExit(f"str() draws {len(lines)} frames, not {len(names)}")
        for k, name in enumerate(names):
            cs = fr[name]
            if not np.allclose(poses[k], cs.tf_to_WCS(hop_limit=ninpos.NO_HOP_LIMIT), atol=1e-12):
                raise SystemExit(f"poses()[{k}] ({name}) is not its walk")
            up = fr.parent_of(name)
            if name != fr.root and up is not None and fr[up] != cs.parent:
                raise SystemExit(f"parent_of({name}) = {up}, its node says otherwise")

    def one_of(got, answers, what):
        if not any(np.allclose(got, a, rtol=0, atol=1e-9) for a in answers):
            raise SystemExit(f"{what}: a result no serial order gives")
''')

SCENARIOS = {
    # poses() racing direct re-parenting and add/remove: the old crash
    # ("double free or corruption" under -O).
    "poses_vs_reparent_and_add": '''
        fr = Frames()
        rng = np.random.default_rng(1)
        fr.add("a", "world", transforms.translation([1.0, 0, 0]))
        fr.add("b", "world", transforms.translation([0, 1.0, 0]))
        for i in range(200):
            fr.add(f"x{i}", "a" if i % 2 else "b", transforms.translation(rng.normal(size=3)))
        def reparent(stop):
            i = 0
            while not stop.is_set():
                fr[f"x{i % 200}"].set_parent(fr["a" if i % 3 else "b"])
                i += 1
        def add_remove(stop):
            i = 0
            while not stop.is_set():
                fr.add(f"t{i}", f"x{i % 200}")
                if i >= 5:
                    fr.remove(f"t{i - 5}")
                i += 1
        def read(stop):
            while not stop.is_set():
                p = fr.poses()
                if p.ndim != 3 or p.shape[1:] != (4, 4):
                    raise SystemExit("bad shape")
                fr.poses(names=["a", "x3", "x10"])
                str(fr)
        race(reparent, add_remove, read, read)
        consistent(fr)
    ''',
    # Model.poses(Q) racing add/remove of frames on the model (a segfault
    # under -O before).
    "model_poses_q_vs_add_remove": '''
        arm = load_urdf(ninpos.__file__.replace("__init__.py", "data/arm.urdf"))
        Q = np.random.default_rng(2).uniform(-1, 1, (8, arm.nq))
        links = list(arm.names)
        ref = arm.poses(Q)
        def add_remove(stop):
            i = 0
            while not stop.is_set():
                arm.add(f"t{i}", links[i % len(links)], transforms.translation([0, 0, 0.1]))
                if i >= 3:
                    arm.remove(f"t{i - 3}")
                i += 1
        def read(stop):
            while not stop.is_set():
                got = arm.poses(Q, names=links)
                if not np.array_equal(got, ref):
                    raise SystemExit("poses(Q) of the links changed")
                full = arm.poses(Q)
                if full.shape[0] != 8 or full.shape[1] < len(links):
                    raise SystemExit("bad shape")
        race(add_remove, read, read)
        consistent(arm)
    ''',
    # Frames.set re-parents and moves in one step: no reader sees the new
    # parent with the old transform.
    "set_reparents_in_one_step": '''
        fr = Frames()
        fr.add("a", "world", transforms.translation([5.0, 0, 0]))
        fr.add("b", "world", transforms.translation([0, 7.0, 0]))
        ta, tb = transforms.translation([0, 0, 1.0]), transforms.translation([0, 0, -2.0])
        fr.set("x", "a", ta)
        answers = [transforms.translation([5.0, 0, 1.0]), transforms.translation([0, 7.0, -2.0])]
        def writer(stop):
            i = 0
            while not stop.is_set():
                fr.set("x", "b" if i % 2 else "a", tb if i % 2 else ta)
                i += 1
        def read(stop):
            while not stop.is_set():
                one_of(fr.poses(names=["x"])[0], answers, "poses")
                one_of(fr.lookup("world", "x").tf, answers, "lookup")
                one_of(fr.poses()[fr.names.index("x")] if "x" in fr else answers[0],
                       answers, "poses()")
        race(writer, read, read)
        consistent(fr)
        if fr.parent_of("x") != fr.name_of(fr["x"].parent):
            raise SystemExit("parent_of disagrees with the node")
    ''',
    # A stamped set_q older than the newest never moves the present.
    "set_q_older_stamp_keeps_the_present": '''
        arm = load_urdf(ninpos.__file__.replace("__init__.py", "data/arm.urdf"))
        arm.cache_time  # noqa
        q_new = np.full(arm.nq, 0.3)
        arm.set_q(q_new, stamp=100.0)
        present = arm.poses()
        rng = np.random.default_rng(3)
        def writer(stop):
            k = 0
            while not stop.is_set():
                arm.set_q(rng.uniform(-1, 1, arm.nq), stamp=99.0 - 1e-4 * (k % 5000))
                k += 1
        def read(stop):
            while not stop.is_set():
                if not np.array_equal(arm.poses(), present):
                    raise SystemExit("the present moved to an older configuration")
                if not np.array_equal(arm.q, q_new):
                    raise SystemExit("q moved to an older configuration")
        race(writer, read, read)
        consistent(arm)
    ''',
    # A floating-base model: set_q of free joints (and refused zero
    # quaternions) against poses() and q: one of the configurations, whole.
    "free_joints_set_q_vs_poses": '''
        arm = load_urdf(ninpos.__file__.replace("__init__.py", "data/arm.urdf"),
                        floating_base=True)
        qa, qb = arm.random_q(1), arm.random_q(2)
        bad = qa.copy()
        bad[3:7] = 0.0
        answers, qs = [], []
        for q in (qa, qb):
            arm.set_q(q)
            answers.append(arm.poses())
            qs.append(arm.q)
        def writer(stop):
            i = 0
            while not stop.is_set():
                arm.set_q(qb if i % 2 else qa)
                try:
                    arm.set_q(bad)
                except ValueError:
                    pass
                else:
                    raise SystemExit("a zero quaternion was taken")
                i += 1
        def read(stop):
            while not stop.is_set():
                one_of(arm.poses(), answers, "poses()")
                one_of(arm.q, qs, "q")
                if not np.array_equal(arm.poses(np.stack([qa, qb])), np.stack(answers)):
                    raise SystemExit("poses(Q) changed")
        race(writer, read, read)
        consistent(arm)
    ''',
    # add/remove against poses(names=...): never a KeyError for a frame the
    # caller did not name.
    "add_remove_vs_selected_poses": '''
        fr = Frames()
        for i in range(50):
            fr.add(f"s{i}", "world" if i == 0 else f"s{i - 1}",
                   transforms.translation([0.1, 0, 0]))
        ref = fr.poses(names=["s49", "s10"])
        def add_remove(stop):
            i = 0
            while not stop.is_set():
                fr.add(f"t{i}", f"s{i % 50}")
                fr.set(f"u{i}", f"new{i}", np.eye(4))
                if i >= 4:
                    fr.remove(f"t{i - 4}")
                    fr.remove(f"u{i - 4}")
                    fr.remove(f"new{i - 4}")
                i += 1
        def read(stop):
            while not stop.is_set():
                if not np.array_equal(fr.poses(names=["s49", "s10"]), ref):
                    raise SystemExit("selected poses changed")
                len(fr), fr.names, str(fr)
        race(add_remove, read, read)
        consistent(fr)
    ''',
    # A re-parent racing the readers' structure: after the race the cached
    # order still matches the nodes.
    "no_torn_structure": '''
        fr = Frames()
        fr.add("a", "world", transforms.translation([1.0, 0, 0]))
        fr.add("b", "world", transforms.translation([0, 1.0, 0]))
        for i in range(100):
            fr.add(f"c{i}", "a")
        def writer(stop):
            i = 0
            while not stop.is_set():
                fr.set(f"c{i % 100}", "b" if (i // 100) % 2 else "a", np.eye(4))
                fr[f"c{(i + 7) % 100}"].set_parent(fr["a" if i % 2 else "b"])
                i += 1
        def read(stop):
            while not stop.is_set():
                fr.poses(); fr.names; fr.children_of("a")
        race(writer, read, read)
        consistent(fr)
        for i in range(100):
            if fr.parent_of(f"c{i}") != fr.name_of(fr[f"c{i}"].parent):
                raise SystemExit("a cached structure no serial order explains")
    ''',
}


@pytest.mark.parametrize("optimize", [False, True], ids=["plain", "-O"])
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_registry_scenario(scenario, optimize):
    code = PRELUDE + textwrap.dedent(SCENARIOS[scenario]) + "\nprint('OK')\n"
    cmd = [sys.executable] + (["-O"] if optimize else []) + ["-c", code]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("OK"), (
        f"exit {res.returncode}\nstdout: {res.stdout[-2000:]}\nstderr: {res.stderr[-4000:]}")


@pytest.mark.skipif(example_robots() is None, reason="needs example-robot-data "
                    "(pip install 'ninpos[test-peers]')")
def test_model_set_q_vs_poses_on_a_real_robot():
    code = PRELUDE + textwrap.dedent('''
        ur5 = load_urdf(example_robots() / "ur_description/urdf/ur5_robot.urdf")
        qa, qb = ur5.random_q(1), ur5.random_q(2)
        answers = []
        for q in (qa, qb):
            ur5.set_q(q)
            answers.append(ur5.poses())
        def writer(stop):
            i = 0
            while not stop.is_set():
                ur5.set_q(qb if i % 2 else qa)
                i += 1
        def read(stop):
            while not stop.is_set():
                one_of(ur5.poses(), answers, "poses()")
        race(writer, read)
        consistent(ur5)
    ''') + "\nprint('OK')\n"
    res = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("OK"), res.stderr[-4000:]
