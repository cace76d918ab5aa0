"""Tables, JSON and plots from a pytest-benchmark run of ``bench_ops``."""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import subprocess

from benchmarks.cases import OPERATIONS

PEERS = ("ninpos", "numpy", "scipy", "pytransform3d", "pinocchio", "matplotlib", "Cython",
         "pytest_benchmark")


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
    """CPU, cores, OS, Python and library versions, date, commit."""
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
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "commit": commit,
    }


def _reference(impls):
    """The ninpos implementation the ratios are taken against, and the floor."""
    ref = next((i for i in impls if i.startswith("ninpos")), None)
    floor = next((i for i in impls if i.startswith("floor")), None)
    return ref, floor


def build(bench, skipped, *, mode, command):
    """The result document: per operation, per size, per implementation."""
    ops = {}
    for b in bench["benchmarks"]:
        e = b["extra_info"]
        per_call = e.get("per_call", 1)
        row = {
            "median_s": b["stats"]["median"] / per_call,
            "iqr_s": b["stats"]["iqr"] / per_call,
            "rounds": b["stats"]["rounds"],
            "iterations": b["stats"].get("iterations", 1),
            "per_call": per_call,
        }
        if "bytes_per_frame" in e:
            row["bytes_per_frame"] = e["bytes_per_frame"]
        op = ops.setdefault(e["op"], {"doc": e["doc"], "size_label": e["size_label"],
                                      "sizes": {}})
        op["sizes"].setdefault(str(e["size"]), {})[e["impl"]] = row
    for (op_name, size, impl), reason in skipped.items():
        fn, label, _ = OPERATIONS[op_name]
        op = ops.setdefault(op_name, {"doc": fn.__doc__.strip().splitlines()[0],
                                      "size_label": label, "sizes": {}})
        op["sizes"].setdefault(str(size), {})[impl] = {"skipped": reason}
    for op in ops.values():
        for rows in op["sizes"].values():
            ref, floor = _reference([i for i in rows if "median_s" in rows[i]])
            for row in rows.values():
                if "median_s" not in row:
                    continue
                if ref is not None:
                    row["ratio_to_ninpos"] = row["median_s"] / rows[ref]["median_s"]
                if floor is not None:
                    row["x_floor"] = row["median_s"] / rows[floor]["median_s"]
    order = list(OPERATIONS)
    ops = {k: ops[k] for k in sorted(ops, key=order.index)}
    for op in ops.values():
        op["sizes"] = dict(sorted(op["sizes"].items(), key=lambda kv: int(kv[0])))
    return {"machine": machine(), "mode": mode, "command": command, "operations": ops}


def fmt_time(s):
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s * 1e9:.3g} ns"


def markdown(result):
    """One markdown table per operation."""
    m = result["machine"]
    lines = [f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, "
             f"NumPy {m['versions']['numpy']}; {m['date']}; `{result['command']}`", ""]
    for name, op in result["operations"].items():
        lines += [f"### {name}: {op['doc']}", ""]
        has_floor = any("x_floor" in r for rows in op["sizes"].values() for r in rows.values())
        has_bytes = any("bytes_per_frame" in r for rows in op["sizes"].values()
                        for r in rows.values())
        head = [op["size_label"], "implementation", "median", "ratio to ninpos"]
        head += ["x floor"] * has_floor + ["bytes/frame"] * has_bytes
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        skips = []
        for size, rows in op["sizes"].items():
            for impl, r in rows.items():
                if "skipped" in r:
                    skips.append(f"- {impl} ({op['size_label']} {size}): {r['skipped']}")
                    continue
                cells = [size, impl, fmt_time(r["median_s"]),
                         f"{r['ratio_to_ninpos']:.2f}" if "ratio_to_ninpos" in r else ""]
                if has_floor:
                    cells.append(f"{r['x_floor']:.2f}" if "x_floor" in r else "")
                if has_bytes:
                    cells.append(f"{r['bytes_per_frame']:.0f}" if "bytes_per_frame" in r else "")
                lines.append("| " + " | ".join(cells) + " |")
        if skips:
            lines += ["", "Skipped:"] + sorted(set(skips))
        lines.append("")
    return "\n".join(lines)


def plot(result, path):
    """Time against size (log-log), one panel per operation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ops = {k: v for k, v in result["operations"].items()
           if any("median_s" in r for rows in v["sizes"].values() for r in rows.values())}
    ncol = 3
    nrow = max(1, -(-len(ops) // ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4.2 * nrow), squeeze=False)
    for ax, (name, op) in zip(axes.flat, ops.items(), strict=False):
        impls = []
        for rows in op["sizes"].values():
            impls += [i for i in rows if "median_s" in rows[i] and i not in impls]
        for impl in impls:
            xs, ys = [], []
            for size, rows in op["sizes"].items():
                if "median_s" in rows.get(impl, {}):
                    xs.append(int(size))
                    ys.append(rows[impl]["median_s"])
            style = "-o" if impl.startswith("ninpos") else ("--" if impl.startswith("floor")
                                                             else ":s")
            ax.plot(xs, ys, style, label=impl, markersize=4,
                    linewidth=2.2 if impl.startswith("ninpos") else 1.3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(op["size_label"])
        ax.set_ylabel("median time per operation [s]")
        ax.set_title(f"{name}\n{op['doc']}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(ops):]:
        ax.set_visible(False)
    m = result["machine"]
    fig.suptitle(f"ninpos and peers: {m['cpu']}, Python {m['python']}, {m['date'][:10]}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
