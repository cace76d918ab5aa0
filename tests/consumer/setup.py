"""Build the consumers of ninpos's Cython interface in place.

Run by ``tests/consumer/build.py`` in a copy of this folder, with
``NINPOS_INCLUDE`` set to ``ninpos.get_include()`` and ``CONSUMER_OPENMP``
to ``1`` (compile ``ninpos_consumer`` with OpenMP) or ``0``:

* ``ninpos_consumer``: the public C API (``from ninpos cimport capi``), -O3;
* ``ninpos_internal_consumer``: the internal interface (``_node``,
  ``_kernels``), -Wall, with nothing but ``include_dirs=[get_include()]``.
"""

import os

from Cython.Build import cythonize
from setuptools import Extension, setup

inc = os.environ["NINPOS_INCLUDE"]
omp = ["-fopenmp"] if os.environ.get("CONSUMER_OPENMP") == "1" else []
exts = [
    Extension("ninpos_consumer", ["ninpos_consumer.pyx"],
              extra_compile_args=["-O3", *omp], extra_link_args=omp),
    Extension("ninpos_internal_consumer", ["ninpos_internal_consumer.pyx"],
              include_dirs=[inc], extra_compile_args=["-Wall"]),
]
setup(ext_modules=cythonize(exts, include_path=[inc], quiet=True),
      script_args=["build_ext", "--inplace", "-j", "2"])
