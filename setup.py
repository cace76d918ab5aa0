"""Build script: cythonize the extension modules with one set of directives.

Environment switches read at build time:

``POS_OFFSET_DEFAULT_HOP_LIMIT``
    Integer >= 0; becomes the C macro of the same name and so
    ``ninpos.pos_offset_default_hop_limit`` (default 1024).
``NINPOS_CYTHON_DEBUG=1``
    Turns bounds checks, wraparound, initialised-checks and line tracing back
    on, and builds without optimisation, for debugging and valgrind runs.
"""

import os
import sys

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup

DEBUG = os.environ.get("NINPOS_CYTHON_DEBUG", "") not in ("", "0")

hop_limit = os.environ.get("POS_OFFSET_DEFAULT_HOP_LIMIT", "1024")
if not hop_limit.isdigit():
    raise SystemExit(
        f"POS_OFFSET_DEFAULT_HOP_LIMIT must be a non-negative integer, got {hop_limit!r}"
    )

directives = {
    "language_level": 3,
    "boundscheck": DEBUG,
    "wraparound": DEBUG,
    "initializedcheck": DEBUG,
    "cdivision": True,
    "embedsignature": True,
    "binding": True,
}
macros = [
    ("POS_OFFSET_DEFAULT_HOP_LIMIT", hop_limit),
    ("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION"),
]
if DEBUG:
    directives["linetrace"] = True
    macros.append(("CYTHON_TRACE_NOGIL", "1"))
    compile_args = ["-O0", "-g", "-ffp-contract=off"]
else:
    # -ffp-contract=off: no fused multiply-adds behind our back, so that the
    # portable and SIMD kernels give the same bits on every architecture.
    compile_args = [] if sys.platform == "win32" else ["-O3", "-ffp-contract=off"]

MODULES = ["traits", "_node", "_coordsys", "_cloud", "_transform", "_bridge", "capi",
           "_transforms"]

extensions = [
    Extension(
        f"ninpos.{name}",
        [f"ninpos/{name}.pyx"],
        # "." lets C headers be included as "ninpos/src/<name>.h".
        include_dirs=[np.get_include(), "ninpos", "."],
        define_macros=macros,
        extra_compile_args=compile_args,
    )
    for name in MODULES
]

setup(
    ext_modules=cythonize(
        extensions,
        compiler_directives=directives,
    ),
)
