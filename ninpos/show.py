"""Seeing a frame tree: ``show_tree``, ``to_dot`` and ``plot_frames``, and
``python -m ninpos.show FILE.urdf [--dot OUT]``.

The command prints the model's tree (``show_tree``); with ``--dot OUT`` it
also renders ``to_dot`` with Graphviz's ``dot`` into ``OUT`` (the format is
OUT's suffix: pdf, png, svg, ...; ``.dot``/``.gv`` writes the source
itself).  Without ``dot`` on the PATH it says so and exits with status 1.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from ninpos._show import MAX_INDENT, plot_frames, show_tree, to_dot

__all__ = ["MAX_INDENT", "main", "plot_frames", "show_tree", "to_dot"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m ninpos.show``.

    Parameters
    ----------
    argv : sequence of str, optional
        The command-line arguments (default ``sys.argv[1:]``): a URDF file,
        and ``--dot OUT`` to render the tree with Graphviz.

    Returns
    -------
    int
        The exit status: 0 on success, 1 when the URDF cannot be loaded.
    """
    ap = argparse.ArgumentParser(prog="python -m ninpos.show",
                                 description="Print a URDF robot's frame tree; optionally "
                                             "render it with Graphviz.")
    ap.add_argument("urdf", help="URDF file")
    ap.add_argument("--dot", metavar="OUT", help="render the tree with Graphviz's dot into OUT "
                                                 "(format from the suffix, e.g. out.pdf)")
    args = ap.parse_args(argv)
    from ninpos.urdf import load_urdf

    try:
        model = load_urdf(args.urdf)
    except (OSError, ValueError) as e:
        print(f"error: cannot load {args.urdf}: {e}", file=sys.stderr)
        return 1
    print(show_tree(model))
    if args.dot:
        out = Path(args.dot)
        src = to_dot(model)
        fmt = out.suffix.lstrip(".").lower()
        if fmt in ("dot", "gv"):
            out.write_text(src)
            return 0
        if not fmt:
            print(f"error: {out} has no suffix to name the output format (e.g. out.pdf)",
                  file=sys.stderr)
            return 1
        exe = shutil.which("dot")
        if exe is None:
            print("error: Graphviz's 'dot' is not installed (e.g. apt-get install graphviz); "
                  f"{out} was not written", file=sys.stderr)
            return 1
        r = subprocess.run([exe, f"-T{fmt}", "-o", str(out)], input=src, text=True,
                           capture_output=True)
        if r.returncode != 0:
            print(f"error: dot failed: {r.stderr.strip()}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
