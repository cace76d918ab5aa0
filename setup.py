"""Build script: cythonize the extension modules with one set of directives.

Environment switches read at build time:

``POS_OFFSET_DEFAULT_HOP_LIMIT``
    Integer >= 0; becomes the C macro of the same name and so
    ``ninpos.pos_offset_default_hop_limit`` (default 1024).
``NINPOS_CYTHON_DEBUG=1``
    Turns bounds checks, wraparound, initialised-checks and line tracing back
    on, and builds without optimisation and with debug symbols, for debugging
    and valgrind runs (release builds are stripped).
"""

import os
import sys

import numpy as np
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext as _build_ext

# The include root: ``cimport ninpos.x`` and ``#include "ninpos/src/x.h"`` both
# resolve from the project root, where setup.py runs (relative, so that the
# headers Cython lists as dependencies stay relative paths), as they do from
# ``ninpos.get_include()`` once installed.
ROOT = "."

DEBUG = os.environ.get("NINPOS_CYTHON_DEBUG", "") not in ("", "0")

# The default itself (1024) is written once, in ninpos/src/pos_defaults.h.
hop_limit = os.environ.get("POS_OFFSET_DEFAULT_HOP_LIMIT")
if hop_limit is not None and not hop_limit.isdigit():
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
macros = [("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")]
if hop_limit is not None:
    macros.append(("POS_OFFSET_DEFAULT_HOP_LIMIT", hop_limit))
link_args = []
if DEBUG:
    directives["linetrace"] = True
    macros.append(("CYTHON_TRACE_NOGIL", "1"))
    compile_args = ["-O0", "-g", "-ffp-contract=off"]
elif sys.platform == "win32":
    compile_args = []
else:
    # -ffp-contract=off: no fused multiply-adds behind our back, so that the
    # portable and SIMD kernels give the same bits on every architecture.
    # -g0 (after Python's own -g): release builds carry no debug information,
    # and on Linux the linker drops the static symbol table too (the modules
    # export only PyInit_*): about 5x smaller modules.
    compile_args = ["-O3", "-g0", "-ffp-contract=off"]
    if sys.platform.startswith("linux"):
        link_args = ["-Wl,--strip-all"]

MODULES = ["_status", "traits", "_node", "_coordsys", "_cloud", "_transform", "_bridge", "capi",
           "_transforms", "_registry", "_ros", "_motion"]

extensions = [
    Extension(
        f"ninpos.{name}",
        [f"ninpos/{name}.pyx"],
        include_dirs=[np.get_include(), ROOT],
        define_macros=macros,
        extra_compile_args=compile_args,
        extra_link_args=link_args,
    )
    for name in MODULES
]

# Cython's runtime (type-checks, buffer and memoryview support, ...) is
# compiled once into this module, which the others import, instead of once
# into each of them.
SHARED_UTILITY = "ninpos._cyutility"
extensions.append(
    Extension(SHARED_UTILITY, [], define_macros=macros, extra_compile_args=compile_args,
              extra_link_args=link_args)
)



class build_ext(_build_ext):
    """Cythonize when the extensions are built, not when setup.py is read:
    an sdist (or any other command) needs no C and runs no Cython."""

    def finalize_options(self):
        from Cython.Build import cythonize

        self.distribution.ext_modules = cythonize(
            extensions,
            compiler_directives=directives,
            shared_utility_qualified_name=SHARED_UTILITY,
        )
        super().finalize_options()


# The shared utility module has no source of its own until cythonize makes it.
setup(ext_modules=extensions[:-1], cmdclass={"build_ext": build_ext})
