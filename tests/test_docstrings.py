"""The public API's docstrings follow numpydoc, checked by
``numpydoc.validate`` (as scikit-learn's ``test_docstrings.py`` does).

Checked: the Python-level public objects of ``ninpos.frames``,
``ninpos.urdf``, ``ninpos.io``, ``ninpos.transforms``, ``ninpos.show`` and
``ninpos.values``: each name of their ``__all__`` defined in a ``.py``
module (classes and functions; module constants carry no docstring of
their own), and the public methods and properties of those classes.  The
compiled objects they re-export (most of ``ninpos.transforms``,
``Coordsys``, ``mapCS``, the Cython methods ``Frames`` inherits from the
registry) are not: their signatures come through ``embedsignature`` and
``binding``, which ``numpydoc.validate`` reads less reliably, and the
Cython layer documents them in its own docstrings and stubs.

The checks (numpydoc's codes):

* ``GL08``: there is a docstring; ``GL03``, ``GL05``, ``GL06``, ``GL07``,
  ``GL09``, ``GL10``: well-formed sections (no double blank lines or tabs,
  known section names, in numpydoc's order).
* ``SS01`` to ``SS05``: a summary, capitalised, ending with a period,
  without leading whitespace, not in the third person ("Return", not
  "Returns").
* ``PR01`` to ``PR10``: every parameter documented, none that does not
  exist, in the signature's order, each with a type (no trailing period,
  standard names such as ``str``, ``bool``) and a description that starts
  with a capital and ends with a period; a space before the colon.
* ``RT01`` to ``RT05``: a Returns section where the function returns a
  value, with the type on its own line and a description; ``YD01``:
  Yields for generators.

Not checked, on purpose: ``ES01`` (an extended summary: short methods need
none), ``SS06`` (the summary on one line: the library wraps summaries at
its line length), ``GL01``/``GL02`` (where the quotes sit: a layout
choice), ``SA01`` (See Also) and ``EX01`` (Examples: given where they help,
and then run by the doctests of ``test_docs.py``).
"""

import importlib
import inspect

import pytest

validate = pytest.importorskip("numpydoc.validate").validate

MODULES = ["ninpos.frames", "ninpos.urdf", "ninpos.io", "ninpos.transforms", "ninpos.show",
           "ninpos.values"]

CHECKS = {"GL03", "GL05", "GL06", "GL07", "GL08", "GL09", "GL10",
          "SS01", "SS02", "SS03", "SS04", "SS05",
          "PR01", "PR02", "PR03", "PR04", "PR05", "PR06", "PR07", "PR08", "PR09", "PR10",
          "RT01", "RT02", "RT03", "RT04", "RT05", "YD01"}


def _python_level(obj):
    """Whether ``obj`` is defined in a Python module (not a compiled one)."""
    module = inspect.getmodule(obj)
    return module is not None and (getattr(module, "__file__", "") or "").endswith(".py")


def public_objects():
    """Dotted names of the checked objects, each once."""
    names = {}
    for mod_name in MODULES:
        module = importlib.import_module(mod_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or not _python_level(obj):
                continue
            qual = f"{obj.__module__}.{obj.__qualname__}"
            names.setdefault(qual, None)
            if inspect.isclass(obj):
                for attr, value in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    if inspect.isfunction(value) or isinstance(value, property):
                        names.setdefault(f"{qual}.{attr}", None)
    return sorted(names)


OBJECTS = public_objects()


def test_the_selection_is_not_empty():
    """The collection finds the Python layer (a renamed module would
    otherwise check nothing)."""
    for name in ("ninpos.frames.Frames.lookup", "ninpos.frames.Frames.poses",
                 "ninpos.urdf.Model.set_q", "ninpos.urdf.load_urdf", "ninpos.urdf.Joint",
                 "ninpos.io.read_tf_bag", "ninpos.transforms.interpolate",
                 "ninpos.show.main", "ninpos.values.CoordCloud.to"):
        assert name in OBJECTS


@pytest.mark.parametrize("name", OBJECTS)
def test_docstring(name):
    errors = [f"{code}: {msg}" for code, msg in validate(name)["errors"] if code in CHECKS]
    assert not errors, f"{name}:\n" + "\n".join(errors)
