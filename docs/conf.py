"""Sphinx configuration of the ninpos documentation.

Build (from the repository root, with the ``docs`` extra installed and ninpos
importable, e.g. built in place and ``PYTHONPATH=$PWD``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The gallery (``examples/plot_*.py``) runs during the build.
"""

import os
import sys
from pathlib import Path

import ninpos

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("MPLBACKEND", "Agg")
# The gallery's scripts and the plot directive run in this process.
sys.path.insert(0, str(ROOT / "examples"))  # chunked_cloud for its gallery page

project = "ninpos"
author = "ninpos developers"
copyright = "ninpos developers"
release = version = ninpos.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "matplotlib.sphinxext.plot_directive",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "generated/*.md5"]
html_theme = "alabaster"
html_static_path = ["_static"]
# page_width and body_max_width: room for a 100-column code line (the
# project's line length, in _static/custom.css's font size) beside the
# sidebar in a 1280-pixel window; longer lines scroll.
html_theme_options = {"description": "Fast, correct coordinate-frame trees for Python",
                      "fixed_sidebar": True, "page_width": "1200px",
                      "body_max_width": "920px"}

# MyST: the hand-written pages are Markdown; headings get anchors for links.
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

# API reference: autosummary writes one page a public name.
autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"            # signatures come from the docstrings / embedsignature
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False

# The gallery: every examples/plot_*.py runs; chunked_cloud.py is the command-line
# example itself, run (small) by plot_chunked_cloud.py.
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"(^|/)chunked_cloud\.py$",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "image_scrapers": ("matplotlib",),
    "show_memory": False,
    # No sg_execution_times page: its table loads jQuery and DataTables from
    # CDNs, which an offline reader cannot reach.
    "write_computation_times": False,
    "plot_gallery": "True",
}

plot_include_source = True
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 100)]

nitpicky = False
suppress_warnings = ["myst.header"]


def _readme_link(app, docname, source):
    """docs/design.md links the README, which is outside the site: point the
    link at the site's front page (which opens like the README) instead."""
    if docname == "design":
        source[0] = source[0].replace("](../README.md)", "](index.rst)")


def setup(app):
    app.connect("source-read", _readme_link)
