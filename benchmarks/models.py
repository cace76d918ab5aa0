"""Robot models and named frames: ``python -m benchmarks.models [--quick]``.

Measured in one run, side by side, on the URDFs of ``example-robot-data``
(UR5 and Talos full v2):

* ``set_q`` then ``poses()`` (a new ``(n, 4, 4)`` array) against Pinocchio's
  ``forwardKinematics`` + ``updateFramePlacements`` alone (its C++, no reads)
  and followed by reading every link's ``oMf`` as NumPy;
* ``poses(Q)`` for B = 1e4 configurations against a Python loop over
  Pinocchio (FK + frames + reads) and Pinocchio's FK + frames per
  configuration;
* Talos with a floating base (``load_urdf(floating_base=True)``, Pinocchio's
  ``JointModelFreeFlyer``): ``poses(Q)`` for B = 1e4 against a Python loop
  over Pinocchio (FK + frames + reads);
* dm_control's MJCF humanoid (``load_mjcf``): ``set_qpos`` then ``poses()``
  against ``mujoco.mj_kinematics`` and copying ``xpos``/``xmat`` (and the
  sites' too), and ``poses(qpos=Q)`` for B = 1e4 against a Python loop over
  ``mj_kinematics`` (copying ``xpos``/``xmat``);
* ``Frames.poses()`` on a 1e5-frame random tree, per frame;
* building a 1e5-frame ``Frames`` with ``add``;
* ``load_urdf`` of the UR5 and Talos beside Pinocchio's ``buildModelFromUrdf`` and
  pytransform3d's ``UrdfTransformManager.load_urdf``;
* the other Python libraries a user would pick instead, where they are
  installed (kinpy; roboticstoolbox-python's ``fkine_all``, on the URDF
  without visuals, which its xacro step fails on; pytorch-kinematics on the
  CPU); each absent one is listed as skipped with the reason.

Each figure is timed by the suite's one timer (``benchmarks.common.measure``):
ninpos and the peers of one row take turns, and each figure is the minimum
over the repeats (the machine is shared: read the ratios within one run).
Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import os
import re
import sys

import numpy as np

import ninpos
from ninpos.urdf import example_robots

from benchmarks.common import measure

ROBOTS = {
    "UR5": "ur_description/urdf/ur5_robot.urdf",
    "Talos": "talos_data/robots/talos_full_v2.urdf",
}
MOVING = ("revolute", "continuous", "prismatic")




def us(t):
    return f"{t * 1e6:.2f} µs"


def pin_config(pm, pin, model, q):
    vals = {n: q[model.q_slice(n)][0] for n in model.joint_names if n != ninpos.urdf.ROOT_JOINT}
    qp = pin.neutral(pm)
    if model.joint_names[:1] == (ninpos.urdf.ROOT_JOINT,):
        qp[:7] = q[:7]          # x y z qx qy qz qw in both
    for j in model.joints:
        if j.type in MOVING:
            v = j.mimic[1] * vals[j.mimic[0]] + j.mimic[2] if j.mimic else vals[j.name]
            jm = pm.joints[pm.getJointId(j.name)]
            if jm.nq == 2:
                qp[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
            else:
                qp[jm.idx_q] = v
    return qp


def robot_rows(name, path, quick, skipped):
    """Rows (what, ninpos, peer, ratio) for one robot."""
    rows = []
    rep = 3 if quick else 7
    model = ninpos.load_urdf(path)
    rng = np.random.default_rng(0)
    q = model.random_q(rng)
    cases = {"ours": lambda: (model.set_q(q), model.poses())}
    pin = _import("pinocchio", skipped, "Pinocchio (pip install pin)")
    if pin is not None:
        pm = pin.buildModelFromUrdf(str(path))
        pd = pm.createData()
        qp = pin_config(pm, pin, model, q)
        fids = [pm.getFrameId(link, pin.BODY) for link in model.names]

        def fk():
            pin.forwardKinematics(pm, pd, qp)
            pin.updateFramePlacements(pm, pd)

        def fk_read():
            fk()
            return [pd.oMf[i].homogeneous for i in fids]

        cases.update(fk=fk, fk_read=fk_read)
    t = measure(cases, repeat=rep)
    t_ours = t["ours"]
    if pin is not None:
        t_fk, t_fk_read = t["fk"], t["fk_read"]
        rows.append((f"{name}: set_q + poses() vs Pinocchio FK + frames + read every oMf",
                     us(t_ours), us(t_fk_read), f"{t_fk_read / t_ours:.1f}x faster"))
        rows.append((f"{name}: set_q + poses() vs Pinocchio FK + frames (C++, no reads)",
                     us(t_ours), us(t_fk), f"{t_ours / t_fk:.2f}x Pinocchio's time"))
    else:
        rows.append((f"{name}: set_q + poses()", us(t_ours), "-", "-"))
    B = 1000 if quick else 10_000
    Q = np.stack([model.random_q(rng) for _ in range(B)])
    out = np.empty((B, len(model), 4, 4))
    cases = {"batch": lambda: model.poses(Q), "batch_out": lambda: model.poses(Q, out=out)}
    if pin is not None:
        QP = [pin_config(pm, pin, model, qq) for qq in Q[:1000]]

        def loop():
            for qq in QP:
                pin.forwardKinematics(pm, pd, qq)
                pin.updateFramePlacements(pm, pd)
                [pd.oMf[i].homogeneous for i in fids]

        cases["loop"] = loop
    t = measure(cases, repeat=rep)
    t_batch, t_batch_out = t["batch"], t["batch_out"]
    if pin is not None:
        t_loop = t["loop"] * B / len(QP)
        rows.append((f"{name}: poses(Q), B={B}, vs a Python loop over Pinocchio (FK+frames+reads)",
                     us(t_batch / B) + " /config", us(t_loop / B) + " /config",
                     f"{t_loop / t_batch:.1f}x faster"))
        rows.append((f"{name}: poses(Q) per configuration vs Pinocchio FK + frames (C++)",
                     us(t_batch / B), us(t_fk), f"{t_batch / B / t_fk:.2f}x Pinocchio's time"))
        rows.append((f"{name}: poses(Q, out=) per configuration vs Pinocchio FK + frames",
                     us(t_batch_out / B), us(t_fk),
                     f"{t_batch_out / B / t_fk:.2f}x Pinocchio's time"))
    else:
        rows.append((f"{name}: poses(Q), B={B}", us(t_batch / B) + " /config", "-", "-"))
    rows += peer_rows(name, path, model, q, quick, skipped)
    return rows


def peer_rows(name, path, model, q, quick, skipped):
    """The other libraries on the same robot: FK of every link."""
    rows = []
    vals = {j.name: (j.mimic[1] * dict(zip(model.joint_names, q, strict=True))[j.mimic[0]]
                     + j.mimic[2]) if j.mimic else None for j in model.joints if j.type in MOVING}
    vals = {k: (v if v is not None else q[model.joint_names.index(k)]) for k, v in vals.items()}
    cases = {"ours": lambda: (model.set_q(q), model.poses())}
    labels = {}
    ptm = _import("pytransform3d.urdf", skipped, "pytransform3d")
    if ptm is not None:
        tm = ptm.UrdfTransformManager()
        tm.load_urdf(path.read_text())

        def p3d():
            for k, v in vals.items():
                tm.set_joint(k, v)
            return [tm.get_transform(link, model.root) for link in model.names]

        cases["p3d"] = p3d
        labels["p3d"] = f"{name}: set joints + every link pose, pytransform3d UrdfTransformManager"
    kp = _import("kinpy", skipped, "kinpy (pip install kinpy)")
    if kp is not None:
        try:
            with contextlib.redirect_stdout(io.StringIO()), \
                    contextlib.redirect_stderr(io.StringIO()):   # its parser's warnings
                chain = kp.build_chain_from_urdf(path.read_bytes())
            kq = {k: v for k, v in vals.items() if k in chain.get_joint_parameter_names()}
            cases["kinpy"] = lambda: chain.forward_kinematics(kq)
            labels["kinpy"] = f"{name}: every link pose, kinpy forward_kinematics"
        except Exception as exc:   # noqa: BLE001  (reported, not hidden)
            skipped[f"kinpy on {name}"] = f"failed: {type(exc).__name__}: {exc}"[:160]
    rtb = _import("roboticstoolbox", skipped, "roboticstoolbox-python")
    if rtb is not None:
        try:
            robot = rtb.Robot.URDF(io.StringIO(kinematics_only(path)))
            qr = np.zeros(robot.n)
            cases["rtb"] = lambda: robot.fkine_all(qr)
            labels["rtb"] = f"{name}: every link pose, roboticstoolbox fkine_all"
        except Exception as exc:   # noqa: BLE001  (reported, not hidden)
            skipped[f"roboticstoolbox on {name}"] = f"failed: {type(exc).__name__}: {exc}"[:160]
    _import("pytorch_kinematics", skipped, "pytorch-kinematics")
    t = measure(cases, repeat=3 if quick else 5)
    for key, label in labels.items():
        rows.append((label, us(t["ours"]), us(t[key]), f"{t[key] / t['ours']:.0f}x faster"))
    return rows


def kinematics_only(path):
    """The URDF without <visual>/<collision> (roboticstoolbox's xacro step
    fails on these files' mesh URIs; kinematics do not need them)."""
    return re.sub(r"<(visual|collision)>.*?</\1>", "", path.read_text(), flags=re.S)


def _import(module, skipped, label):
    if importlib.util.find_spec(module.split(".")[0]) is None:
        skipped[label] = "not installed"
        return None
    try:
        return importlib.import_module(module)
    except Exception as exc:   # noqa: BLE001  (reported, not hidden)
        skipped[label] = f"import failed: {type(exc).__name__}: {exc}"[:160]
        return None


def floating_rows(path, quick, skipped):
    """Talos on a free joint: poses(Q) against a Python loop over Pinocchio."""
    pin = _import("pinocchio", skipped, "Pinocchio (pip install pin)")
    if pin is None:
        return []
    model = ninpos.load_urdf(path, floating_base=True)
    pm = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    pd = pm.createData()
    fids = [pm.getFrameId(link, pin.BODY) for link in model.names]
    rng = np.random.default_rng(2)
    B = 1000 if quick else 10_000
    Q = np.stack([model.random_q(rng) for _ in range(B)])
    QP = [pin_config(pm, pin, model, qq) for qq in Q[:1000]]

    def loop():
        for qq in QP:
            pin.forwardKinematics(pm, pd, qq)
            pin.updateFramePlacements(pm, pd)
            [pd.oMf[i].homogeneous for i in fids]

    out = np.empty((B, len(model), 4, 4))
    t = measure({"batch": lambda: model.poses(Q), "out": lambda: model.poses(Q, out=out),
                 "loop": loop}, repeat=3 if quick else 5)
    t_loop = t["loop"] * B / len(QP)
    return [(f"Talos, floating base: poses(Q{arg}), B={B}, vs a Python loop over Pinocchio "
             f"(FK+frames+reads)", us(t[key] / B) + " /config", us(t_loop / B) + " /config",
             f"{t_loop / t[key]:.1f}x faster (goal 20x)")
            for key, arg in (("batch", ""), ("out", ", out=out"))]


def dm_control_file(rel):
    """A file of the installed dm_control package (found, not imported), or None."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = os.path.join(list(spec.submodule_search_locations)[0], rel)
    return path if os.path.isfile(path) else None


def mjcf_rows(quick, skipped):
    """dm_control's humanoid from MJCF against MuJoCo's own kinematics."""
    mujoco = _import("mujoco", skipped, "MuJoCo (pip install mujoco)")
    path = dm_control_file("suite/humanoid.xml")
    if path is None:
        skipped["MJCF humanoid"] = "dm_control's files are not installed (pip install dm-control)"
    if mujoco is None or path is None:
        return []
    model = ninpos.load_mjcf(path)
    m = mujoco.MjModel.from_xml_path(path)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    B = 1000 if quick else 10_000
    Q = np.tile(m.qpos0, (B, 1))
    Q += rng.uniform(-1, 1, Q.shape)
    Q[:, 3:7] /= np.linalg.norm(Q[:, 3:7], axis=1, keepdims=True)     # the free joint's quat
    qpos = Q[0]

    def mj():
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        return d.xpos.copy(), d.xmat.copy()

    def mj_sites():
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        return d.xpos.copy(), d.xmat.copy(), d.site_xpos.copy(), d.site_xmat.copy()

    def loop():
        for q in Q[:1000]:
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            d.xpos.copy()
            d.xmat.copy()

    X, M = np.empty((1000, m.nbody, 3)), np.empty((1000, m.nbody, 9))
    SX, SM = np.empty((1000, m.nsite, 3)), np.empty((1000, m.nsite, 9))

    def loop_sites():
        for b, q in enumerate(Q[:1000]):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            X[b], M[b], SX[b], SM[b] = d.xpos, d.xmat, d.site_xpos, d.site_xmat

    rep = 3 if quick else 7
    t = measure({"ours": lambda: (model.set_qpos(qpos), model.poses()), "mj": mj,
                 "mj_sites": mj_sites}, repeat=rep)
    out = np.empty((B, len(model), 4, 4))
    tb = measure({"batch": lambda: model.poses(qpos=Q), "out": lambda: model.poses(qpos=Q, out=out),
                  "loop": loop, "loop_sites": loop_sites}, repeat=3 if quick else 5)
    t_loop = tb["loop"] * B / 1000
    t_loop_sites = tb["loop_sites"] * B / 1000
    n = f"{len(model.body_names)} bodies, {len(model.site_names)} sites"
    return [
        (f"MJCF humanoid ({n}): set_qpos + poses() vs mj_kinematics + copy xpos, xmat",
         us(t["ours"]), us(t["mj"]), f"{t['ours'] / t['mj']:.2f}x MuJoCo's time (goal 1.5x)"),
        ("MJCF humanoid: set_qpos + poses() vs mj_kinematics + copy body and site poses",
         us(t["ours"]), us(t["mj_sites"]), f"{t['ours'] / t['mj_sites']:.2f}x MuJoCo's time"),
    ] + [(f"MJCF humanoid: poses(qpos=Q{arg}), B={B}, vs a Python loop over mj_kinematics "
          f"(+ copy xpos, xmat)", us(tb[key] / B) + " /config", us(t_loop / B) + " /config",
          f"{t_loop / tb[key]:.1f}x faster (goal 3x)")
         for key, arg in (("batch", ""), ("out", ", out=out"))] + [
        (f"MJCF humanoid: poses(qpos=Q, out=out), B={B}, vs a Python loop over mj_kinematics "
         f"storing body and site poses", us(tb["out"] / B) + " /config",
         us(t_loop_sites / B) + " /config", f"{t_loop_sites / tb['out']:.1f}x faster")]


def frames_rows(quick):
    n = 10_000 if quick else 100_000
    rng = np.random.default_rng(1)
    parents = [int(p) for p in (rng.random(n) * np.arange(n))]
    tfs = [ninpos.transforms.from_rotvec(rng.normal(size=3), rng.normal(size=3))
           for _ in range(n)]
    names = ["world"] + [f"f{i}" for i in range(n)]
    built = []

    def build():
        fr = ninpos.Frames()
        add = fr.add
        for i in range(n):
            add(names[i + 1], names[parents[i]], tfs[i])
        built[:] = [fr]

    t_build = measure({"build": build}, number=1, repeat=3, warmup=0)["build"]
    fr = built[0]
    fr.poses()                                   # the order is built once
    out = np.empty((n + 1, 4, 4))
    t = measure({"new": lambda: fr.poses(), "out": lambda: fr.poses(out=out),
                 "copy": lambda: np.copyto(out, out[::-1])}, repeat=5)
    t_new, t_out, t_copy = t["new"], t["out"], t["copy"]
    return [
        (f"Frames.poses() on a {n:.0e}-frame random tree (new array)",
         f"{t_new / n * 1e9:.1f} ns/frame", "goal 15 ns", ""),
        ("Frames.poses(out=) on the same tree", f"{t_out / n * 1e9:.1f} ns/frame",
         f"floor: np.copyto of the poses {t_copy / n * 1e9:.1f} ns/frame", ""),
        (f"building a {n:.0e}-frame Frames with add", f"{t_build:.3f} s", "goal 0.3 s", ""),
    ]


def load_rows(robot, path, skipped):
    """``load_urdf`` of one robot beside the other loaders."""
    rows = []
    cases = {"ninpos": lambda: ninpos.load_urdf(path)}
    pin = _import("pinocchio", skipped, "Pinocchio (pip install pin)")
    if pin is not None:
        cases["Pinocchio buildModelFromUrdf"] = lambda: pin.buildModelFromUrdf(str(path))
    ptm = _import("pytransform3d.urdf", skipped, "pytransform3d")
    if ptm is not None:
        text = path.read_text()
        cases["pytransform3d UrdfTransformManager.load_urdf"] = \
            lambda: ptm.UrdfTransformManager().load_urdf(text)
    rtb = _import("roboticstoolbox", skipped, "roboticstoolbox-python")
    if rtb is not None:
        text_rtb = kinematics_only(path)
        cases["roboticstoolbox Robot.URDF (no visuals)"] = \
            lambda: rtb.Robot.URDF(io.StringIO(text_rtb))
    times = measure(cases, repeat=3)
    t = times.pop("ninpos")
    for label, tp in times.items():
        rows.append((f"load_urdf of {robot} vs {label}", f"{t * 1e3:.1f} ms", f"{tp * 1e3:.1f} ms",
                     f"{tp / t:.1f}x"))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.models",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    args = ap.parse_args(argv)
    d = example_robots()
    skipped: dict[str, str] = {}
    rows = []
    if d is None:
        skipped["example-robot-data"] = "not installed: no URDFs (pip install example-robot-data)"
    else:
        for name, rel in ROBOTS.items():
            rows += robot_rows(name, d / rel, args.quick, skipped)
        rows += floating_rows(d / ROBOTS["Talos"], args.quick, skipped)
        for name in ("UR5", "Talos"):
            rows += load_rows(name, d / ROBOTS[name], skipped)
    rows += mjcf_rows(args.quick, skipped)
    rows += frames_rows(args.quick)
    print(f"ninpos {ninpos.__version__}, Python {sys.version.split()[0]}, NumPy {np.__version__}, "
          f"{os.cpu_count()} CPUs, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    print()
    print("| what | ninpos | peer / reference | ratio |")
    print("|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    if skipped:
        print()
        for k, v in sorted(skipped.items()):
            print(f"- skipped {k}: {v}")


if __name__ == "__main__":
    main()
