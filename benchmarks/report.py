"""Tables, JSON and plots of one run of the suite (``benchmarks.run``).

``python -m benchmarks.report results/<file>.json`` prints the Markdown of a
run again: the summary table of the top-level README, one table per
operation (as in ``benchmarks/README.md``) and the transform helpers' table.
"""

from __future__ import annotations

import datetime
import importlib
import json
import os
import platform
import subprocess
import sys

PEERS = ("ninpos", "numpy", "scipy", "pytransform3d", "pinocchio", "matplotlib", "Cython")
LIMIT = "C limit"       # benchmarks.limit.LIMIT (not imported: no compiler needed here)


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine():
    """CPU, cores, OS, Python and library versions, date, commit, load."""
    versions = {}
    for name in PEERS:
        try:
            versions[name] = importlib.import_module(name).__version__
        except Exception:       # not installed, or no version
            versions[name] = None
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=os.path.dirname(__file__)).stdout.strip()
    except OSError:
        commit = ""
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "commit": commit,
        "load_average_1min": load,
        "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def _reference(rows):
    """The ninpos implementation the ratios are taken against."""
    return next((i for i, r in rows.items() if i.startswith("ninpos") and "time_s" in r), None)


def build(results, operations, *, mode, command, timing, elapsed):
    """The result document: per operation, per size, per implementation."""
    from benchmarks import limit

    ops = {}
    for name, by_size in results.items():
        fn, label, _sizes = operations[name]
        sizes = {}
        for size, rows in by_size.items():
            ref = _reference(rows)
            lim = rows.get(LIMIT, {}).get("time_s")
            for row in rows.values():
                if "time_s" not in row:
                    continue
                if ref is not None:
                    row["ratio_to_ninpos"] = row["time_s"] / rows[ref]["time_s"]
                if lim:
                    row["x_limit"] = row["time_s"] / lim
                if row.get("hops"):
                    row["per_hop_s"] = row["time_s"] / row["hops"]
            sizes[str(size)] = rows
        ops[name] = {"doc": (fn.__doc__ or "").strip().splitlines()[0], "size_label": label,
                     "sizes": sizes}
    try:
        walk = limit.variant()
    except RuntimeError as exc:
        walk = f"not built: {exc}"
    return {"machine": machine(), "mode": mode, "command": command,
            "timer": {"stat": "min", **timing}, "elapsed_s": round(elapsed, 1),
            "c_limit_walk": walk, "operations": ops}


def fmt_time(s):
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s * 1e9:.3g} ns"


def fmt_size(n):
    """1000 and below as they are; larger powers of ten as 1e5, 1e6."""
    n = int(n)
    exp = len(str(n)) - 1
    return f"1e{exp}" if n > 1000 and n == 10 ** exp else str(n)


def header(result):
    m = result["machine"]
    v = m["versions"]
    peers = ", ".join(f"{k} {v[k]}" for k in ("numpy", "scipy", "pytransform3d", "pinocchio")
                      if v.get(k))
    load = m.get("load_average_1min")
    return (f"{m['date'][:16].replace('T', ' ')}, {m['cpu']}, {m['cores']} cores"
            + (f" (load average {load:.1f})" if load is not None else "")
            + f", Python {m['python']}, {peers}; commit {m['commit']}; "
            f"`{result['command']}` ({result['elapsed_s'] / 60:.1f} min, mode "
            f"{result['mode']}); minimum of {result['timer'].get('repeat')} repeats, the "
            f"implementations taking turns; C limit walks: {result['c_limit_walk']}.")


def op_table(name, op):
    """One Markdown table: every implementation of ``name`` at every size."""
    rows_all = [r for rows in op["sizes"].values() for r in rows.values()]
    has_limit = any("x_limit" in r for r in rows_all)
    has_hop = any("per_hop_s" in r for r in rows_all)
    has_bytes = any("bytes_per_frame" in r for r in rows_all)
    head = [op["size_label"], "implementation", "time", "ratio to ninpos"]
    head += ["x C limit"] * has_limit + ["per hop"] * has_hop + ["bytes/frame"] * has_bytes
    lines = [f"### {name}: {op['doc']}", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    skips = []
    for size, rows in op["sizes"].items():
        for impl, r in rows.items():
            if "skipped" in r:
                skips.append(f"- {impl} ({op['size_label']} {size}): {r['skipped']}")
                continue
            cells = [size, impl, fmt_time(r["time_s"]),
                     fmt_ratio(r["ratio_to_ninpos"]) if "ratio_to_ninpos" in r else ""]
            if has_limit:
                cells.append(fmt_ratio(r["x_limit"]) if "x_limit" in r else "")
            if has_hop:
                cells.append(fmt_time(r["per_hop_s"]) if "per_hop_s" in r else "")
            if has_bytes:
                cells.append(f"{r['bytes_per_frame']:.0f}" if "bytes_per_frame" in r else "")
            lines.append("| " + " | ".join(cells) + " |")
    if skips:
        lines += ["", "Skipped:"] + sorted(set(skips))
    return "\n".join(lines + [""])


#: The summary table: (operation, sizes (None: all), the ninpos row, what it is).
SUMMARY = [
    ("frame_to_world", None, "ninpos", "frame -> world, new 4x4"),
    ("frame_to_world_locked", None, "ninpos locked", "the same, locked"),
    ("leaf_to_leaf", None, "ninpos", "leaf -> leaf, `mapCS(a, b).tf`"),
    ("move_then_query", None, "ninpos", "move a frame, re-query"),
    ("bridge", None, "ninpos bridge", "bridge, nothing moved"),
    ("map_points_f64", None, "ninpos CoordTf out=", "map float64 points, `t(p, out=o)`"),
    ("map_points_f32", None, "ninpos CoordTf out=", "map float32 points, `t(p, out=o)`"),
    ("tree_poses", None, "ninpos poses(out=)", "every world pose of a tree, per frame"),
    ("build_tree", None, "ninpos", "build a tree"),
    ("capi_walk", None, "ninpos cimport capi, nogil", "Cython consumer walk, no GIL"),
]
#: Summary columns: title -> implementation names, the first present is shown.
COLUMNS = {
    "C limit": (LIMIT,),
    "NumPy": ("numpy", "numpy out=", "numpy P @ R.T + t", "numpy dict tree",
              "numpy stored pose .copy()", "numpy loop of @, out="),
    "pytransform3d": ("pytransform3d check=False", "pytransform3d", "pytransform3d transform"),
    "Pinocchio": ("pinocchio FK", "pinocchio FK + actInv"),
    "SciPy": ("scipy Rotation.apply",),
}


def fmt_ratio(x):
    return f"{x:.3g}x" if x < 100 else f"{x:.0f}x"


def _cell(rows, names, ref):
    for name in names:
        r = rows.get(name)
        if r and "time_s" in r:
            if name == LIMIT:       # how far ninpos is from the limit
                return f"{fmt_time(r['time_s'])} (ninpos: {fmt_ratio(ref / r['time_s'])})"
            return f"{fmt_time(r['time_s'])} ({fmt_ratio(r['time_s'] / ref)})"
    return ""


def summary(result):
    """The top-level README's table: ninpos's time; each peer's time with its
    ratio to ninpos's (above 1x: slower than ninpos); the C limit's time with
    ninpos's ratio to it (how many times the limit ninpos takes)."""
    head = ["operation", "size", "ninpos", *COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for op_name, sizes, impl, what in SUMMARY:
        op = result["operations"].get(op_name)
        if op is None:
            continue
        first = True
        for size, rows in op["sizes"].items():
            if (sizes is not None and int(size) not in sizes) or "time_s" not in rows.get(impl, {}):
                continue
            ref = rows[impl]["time_s"]
            extra = rows[impl].get("bytes_per_frame")
            cells = [what if first else "", f"{op['size_label']} {fmt_size(size)}",
                     fmt_time(ref) + (f", {extra:.0f} B/frame" if extra else "")]
            cells += [_cell(rows, names, ref) for names in COLUMNS.values()]
            lines.append("| " + " | ".join(cells) + " |")
            first = False
    return "\n".join(lines + [""])


TF_COLUMNS = ("scipy Rotation", "scipy RigidTransform", "pytransform3d")


def transforms_table(result):
    """The transform helpers in one table: time per transform, per peer."""
    ops = {k: v for k, v in result["operations"].items() if k.startswith("tf_")}
    if not ops:
        return ""
    head = ["helper", "N", "ninpos", *TF_COLUMNS, "NumPy by hand"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, op in ops.items():
        for size, rows in op["sizes"].items():
            def t(impl, rows=rows):
                r = rows.get(impl, {})
                return fmt_time(r["time_s"]) if "time_s" in r else "–"
            numpy = [f"{t(i)}" + (f" ({i[6:]})" if i != "numpy" else "")
                     for i in rows if i.startswith("numpy") and "time_s" in rows[i]]
            lines.append("| " + " | ".join(
                [f"`{name[3:]}`", "single" if size == "1" else fmt_size(size),
                 t("ninpos"), *(t(c) for c in TF_COLUMNS),
                 ", ".join(numpy) or "–"]) + " |")
    return "\n".join(lines + [""])


def markdown(result):
    """The whole run as Markdown: header, summary, the tables per operation."""
    parts = [f"Run: {header(result)}", "", "## Summary", "", summary(result),
             "## Per operation", ""]
    parts += [op_table(name, op) for name, op in result["operations"].items()
              if not name.startswith("tf_")]
    tf = transforms_table(result)
    if tf:
        parts += ["## Transform helpers (time per transform; single: one call)", "", tf]
    return "\n".join(parts)


def plot(result, path):
    """Time against size (log-log), one panel per operation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ops = {k: v for k, v in result["operations"].items()
           if any("time_s" in r for rows in v["sizes"].values() for r in rows.values())}
    ncol = 3
    nrow = max(1, -(-len(ops) // ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4.2 * nrow), squeeze=False)
    for ax, (name, op) in zip(axes.flat, ops.items(), strict=False):
        impls = []
        for rows in op["sizes"].values():
            impls += [i for i in rows if "time_s" in rows[i] and i not in impls]
        for impl in impls:
            xs, ys = [], []
            for size, rows in op["sizes"].items():
                if "time_s" in rows.get(impl, {}):
                    xs.append(int(size))
                    ys.append(rows[impl]["time_s"])
            style = "-o" if impl.startswith("ninpos") else ("--" if impl.startswith(LIMIT)
                                                             else ":s")
            ax.plot(xs, ys, style, label=impl, markersize=4,
                    linewidth=2.2 if impl.startswith("ninpos") else 1.3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(op["size_label"])
        ax.set_ylabel("time per operation [s] (min of repeats)")
        ax.set_title(f"{name}\n{op['doc']}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(ops):]:
        ax.set_visible(False)
    m = result["machine"]
    fig.suptitle(f"ninpos, its peers and the C limit: {m['cpu']}, Python {m['python']}, "
                 f"{m['date'][:10]}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        raise SystemExit("usage: python -m benchmarks.report <results/file.json>")
    with open(argv[0]) as f:
        result = json.load(f)
    if "timer" not in result:
        raise SystemExit(f"{argv[0]}: written by the suite's earlier pytest-benchmark "
                         "harness (medians), which this report does not read")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
