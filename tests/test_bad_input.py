"""Bad input for every public call (docs/design.md, "Errors and status codes").

Each case checks the exception type, that the message names the problem, and
that nothing changed: local ``tf``, parent, world transform, depth and lock
state of every coordinate system of the tree.

Decisions recorded here (and in docs/hardening.md):

* integer, float32 and float64 arrays (either byte order) are accepted and
  converted to native float64 exactly; complex, object, bool, str, float16
  (too coarse for the 1e-6 rotation check) and longdouble (would round
  silently) are refused with ``TypeError``;
* ``out=`` buffers must be native float64, C-contiguous, writeable and of the
  tf shape (a big-endian ``out`` is refused rather than written in the wrong
  byte order);
* ``hop_limit`` must be an integer (``__index__``): floats and bools raise
  ``TypeError``, negative values ``ValueError``, values beyond a C long
  ``OverflowError``.
"""

import copy
import pickle

import numpy as np
import pytest

from ninpos import (
    WCS,
    Bridge,
    Coordsys,
    CoordTf,
    CoordValue,
    HopLimitExceededError,
    Traits,
    mapCS,
    tf_series,
    traits,
)

from frame_model import embed
from helpers import random_tf

TRAITS = [traits.Rigid3, traits.Affine3, traits.Offset3, traits.Rigid2]
IDS = [t.name for t in TRAITS]


class Tree:
    """root -> mid -> leaf, plus a locked side branch, all of one traits."""

    def __init__(self, tr):
        self.tr = tr
        self.root = Coordsys(WCS, random_tf(tr, 1), traits=tr, name="root")
        self.mid = Coordsys(self.root, random_tf(tr, 2), name="mid")
        self.leaf = Coordsys(self.mid, random_tf(tr, 3), name="leaf")
        self.side = Coordsys(self.root, random_tf(tr, 4), name="side")
        self.side.lock()
        self.all = [self.root, self.mid, self.leaf, self.side]

    def state(self):
        return [(cs.tf.tobytes(), cs.tf_to_WCS().tobytes(), cs.locked, cs.depth,
                 cs.parent.tf_to_WCS().tobytes(), cs.name) for cs in self.all]


@pytest.fixture(params=TRAITS, ids=IDS)
def tree(request):
    t = Tree(request.param)
    before = t.state()
    yield t
    assert t.state() == before, "a rejected call changed the tree"


def bad_tfs(tr):
    """(value, exception, match) for the tf setter and constructor of ``tr``."""
    shape = tr.tf_shape
    ok = random_tf(tr, 0)
    wrong_shape = np.eye(3) if shape == (4, 4) else np.eye(4)
    cases = [
        (wrong_shape, ValueError, r"must have shape"),
        (np.append(ok.ravel(), 0.0), ValueError, r"must have shape"),
        (ok[None], ValueError, r"must have shape"),
        (5.0, ValueError, r"must have shape"),
        (ok.astype(complex), TypeError, r"real numeric array.*complex"),
        (ok.astype(object), TypeError, r"real numeric array.*object"),
        (ok.astype(np.longdouble), TypeError, r"got dtype float128 \(integer, float32 or float64"),
        (ok.astype(bool), TypeError, r"real numeric array.*bool"),
        (ok.astype(np.float16), TypeError, r"got dtype float16 \(integer, float32 or float64"),
        (None, TypeError, r"real numeric array"),
        ("abc", TypeError, r"real numeric array"),
        (np.full(shape, "x").tolist(), TypeError, r"real numeric array"),
        ([[1.0, 2.0], [3.0]], ValueError, r"rectangular numeric array"),
        ({"a": 1}, TypeError, r"real numeric array"),
    ]
    for bad in (np.nan, np.inf, -np.inf):
        m = ok.copy()
        m.flat[1] = bad
        cases.append((m, ValueError, r"NaN or inf"))
    if shape != (3,):
        m = ok.copy()
        m[-1, 0] = 1e-300
        cases.append((m, ValueError, r"last row"))
        m = ok.copy()
        m[-1, -1] = 2.0
        cases.append((m, ValueError, r"last row"))
    if tr in (traits.Rigid3, traits.Rigid2):
        m = ok.copy()
        m[0, 0] += 1e-5   # near but not a rotation: kept as given, so refused
        cases.append((m, ValueError, r"not orthonormal"))
        m = ok.copy()
        m[:2, :2] *= 1.001
        cases.append((m, ValueError, r"not orthonormal"))
        m = ok.copy()
        m[:, 0] *= -1.0    # a reflection: orthonormal, det -1
        m[-1, 0] = 0.0
        cases.append((m, ValueError, r"reflection"))
    if tr is traits.Affine3:
        for lin in (np.zeros((3, 3)), np.diag([1.0, 1.0, 0.0]),
                    np.array([[1.0, 2, 3], [2, 4, 6], [0, 0, 1]]),
                    np.diag([1e-200, 1e-200, 1e-200]) @ np.diag([1, 1, 0.0])):
            m = np.eye(4)
            m[:3, :3] = lin
            cases.append((m, ValueError, r"singular"))
    return cases


def _case_ids(cases):
    return [f"{i}" for i in range(len(cases))]


ALL_BAD_TF = [(tr, *c) for tr in TRAITS for c in bad_tfs(tr)]


@pytest.mark.parametrize("tr, value, exc, match", ALL_BAD_TF,
                         ids=[f"{c[0].name}-{i}" for i, c in enumerate(ALL_BAD_TF)])
def test_bad_tf_everywhere(tr, value, exc, match):
    t = Tree(tr)
    before = t.state()
    for cs in t.all:
        with pytest.raises(exc, match=match):
            cs.tf = value
    if value is not None:   # Coordsys(parent, None) is a copy of parent
        with pytest.raises(exc, match=match):
            Coordsys(t.leaf, value)
        with pytest.raises(exc, match=match):
            Coordsys(WCS, value, traits=tr)
    with pytest.raises(exc, match=match):
        tr.validate(value)
    with pytest.raises(exc, match=match):
        tr.invert_tf(value)
    with pytest.raises(exc, match=match):
        tr.compose(value, random_tf(tr, 0))
    with pytest.raises(exc, match=match):
        tr.compose(random_tf(tr, 0), value)
    with pytest.raises(exc, match=match):
        tr.apply(value, tr.zero())
    assert t.state() == before


REAL_DTYPES = [(tr, dt) for tr in TRAITS
               for dt in ["float32", ">f8", "<f8", "int64", ">i4"]]
# Unsigned and 8-bit integers for offsets (rotations need negative entries).
REAL_DTYPES += [(traits.Offset3, dt) for dt in ["int8", "uint16", ">u8"]]


@pytest.mark.parametrize("tr, dtype", REAL_DTYPES,
                         ids=[f"{tr.name}-{dt}" for tr, dt in REAL_DTYPES])
def test_real_dtypes_are_converted_exactly(tr, dtype):
    # Values exactly representable in every dtype tried.
    if tr is traits.Offset3:
        v = np.array([1.0, 2.0, 3.0]) if "u" in dtype else np.array([1.0, -2.0, 3.0])
    elif tr is traits.Rigid2:
        v = np.array([[0.0, -1, 2], [1, 0, 3], [0, 0, 1]])
    else:
        v = np.array([[0.0, 1, 0, 2], [0, 0, 1, 3], [1, 0, 0, 4], [0, 0, 0, 1]])
    cs = Coordsys(WCS, v.astype(dtype), traits=tr)
    assert cs.tf.dtype == np.float64 and cs.tf.dtype.isnative
    np.testing.assert_array_equal(cs.tf, v)
    cs.tf = v[::-1].copy()[::-1].astype(dtype)    # also from a reversed-stride copy
    np.testing.assert_array_equal(cs.tf, v)


def test_non_contiguous_input_is_read_correctly():
    big = np.zeros((8, 8))
    m = random_tf(traits.Rigid3, 0)
    big[::2, ::2] = m
    cs = Coordsys(WCS, big[::2, ::2])
    np.testing.assert_array_equal(cs.tf, m)
    cs.tf = np.asfortranarray(m)
    np.testing.assert_array_equal(cs.tf, m)


# -- out= buffers ---------------------------------------------------------------------

def bad_outs(tr):
    shape = tr.tf_shape
    ro = np.zeros(shape)
    ro.flags.writeable = False
    wrong = (4, 4) if shape != (4, 4) else (3, 3)
    nc = np.zeros(tuple(2 * s for s in shape))[(slice(None, None, 2),) * len(shape)]
    return [
        (ro, ValueError, r"read-only"),
        (nc, ValueError, r"C-contiguous"),
        (np.zeros(wrong), ValueError, r"shape"),
        (np.zeros(shape + (1,)), ValueError, r"shape"),
        (np.zeros(shape, np.float32), ValueError, r"float64"),
        (np.zeros(shape, ">f8"), ValueError, r"float64"),
        (np.zeros(shape, complex), ValueError, r"float64"),
        (np.zeros(shape).tolist(), TypeError, r"numpy.ndarray"),
        ("out", TypeError, r"numpy.ndarray"),
    ]


ALL_BAD_OUT = [(tr, *c) for tr in TRAITS for c in bad_outs(tr)]


@pytest.mark.parametrize("tr, out, exc, match", ALL_BAD_OUT,
                         ids=[f"{c[0].name}-{i}" for i, c in enumerate(ALL_BAD_OUT)])
def test_bad_out(tr, out, exc, match):
    t = Tree(tr)
    before = t.state()
    snap = np.array(out, copy=True) if isinstance(out, np.ndarray) else None
    for cs in t.all + [Coordsys(traits=tr)]:
        with pytest.raises(exc, match=match):
            cs.tf_to_WCS(out=out)
        with pytest.raises(exc, match=match):
            cs.tf_from_WCS(out=out)
    if snap is not None:
        np.testing.assert_array_equal(out, snap)   # never partly written
    assert t.state() == before


def test_good_out_is_filled_and_returned(tree):
    out = np.full(tree.tr.tf_shape, np.nan)
    r = tree.leaf.tf_to_WCS(out=out)
    assert r is out
    np.testing.assert_array_equal(out, tree.leaf.tf_to_WCS())
    assert tree.leaf.tf_from_WCS(out=out) is out
    np.testing.assert_allclose(embed(tree.tr.name, out),
                               np.linalg.inv(embed(tree.tr.name, tree.leaf.tf_to_WCS())),
                               atol=1e-12)


# -- hop limits -----------------------------------------------------------------------

BAD_HOPS = [
    (2**70, OverflowError, r"hop_limit=1180591620717411303424 is too large"),
    (-(2**70), ValueError, r"hop_limit must be >= 0"),
    (-1, ValueError, r"hop_limit must be >= 0, got -1"),
    (-(2**31), ValueError, r"hop_limit must be >= 0"),
    (1.5, TypeError, r"hop_limit must be an integer, got float"),
    (3.0, TypeError, r"hop_limit must be an integer, got float"),
    (np.float64(3.0), TypeError, r"hop_limit must be an integer, got float64"),
    (float("nan"), TypeError, r"hop_limit must be an integer, got float"),
    (True, TypeError, r"hop_limit must be an integer, got bool"),
    (False, TypeError, r"hop_limit must be an integer, got bool"),
    ("3", TypeError, r"hop_limit must be an integer, got str"),
    (None, TypeError, r"hop_limit must be an integer, got NoneType"),
    ([3], TypeError, r"hop_limit must be an integer, got list"),
    (3 + 0j, TypeError, r"hop_limit must be an integer, got complex"),
]


def _hop_calls(t, h):
    return [
        lambda: t.leaf.tf_to_WCS(hop_limit=h),
        lambda: t.leaf.tf_to_WCS(hop_limit=h, stamp=0.0),
        lambda: t.leaf.tf_from_WCS(hop_limit=h),
        lambda: t.leaf.origin_to(t.side, hop_limit=h),
        lambda: mapCS(t.leaf, t.side, hop_limit=h),
        lambda: mapCS(t.leaf, WCS, hop_limit=h),
        lambda: t.mid.lock(hop_limit=h),
        lambda: Coordsys().tf_to_WCS(hop_limit=h),
    ]


@pytest.mark.parametrize("h, exc, match", BAD_HOPS, ids=[repr(c[0]) for c in BAD_HOPS])
def test_bad_hop_limit(tree, h, exc, match):
    for call in _hop_calls(tree, h):
        with pytest.raises(exc, match=match):
            call()
    assert not tree.mid.locked


def test_hop_limit_is_keyword_only(tree):
    """Every call that walks takes ``hop_limit`` by keyword only (as SciPy's
    options): a positional one raises ``TypeError`` and changes nothing."""
    calls = [lambda: tree.leaf.tf_to_WCS(5), lambda: tree.leaf.tf_from_WCS(5),
             lambda: tree.leaf.origin_to(tree.side, 5), lambda: tree.mid.lock(5),
             lambda: mapCS(tree.leaf, tree.side, 5), lambda: Bridge(tree.leaf, tree.side, 5),
             lambda: tf_series(tree.leaf, WCS, [0.0], None, 5)]
    for call in calls:
        with pytest.raises(TypeError, match="positional argument"):
            call()
    assert not tree.mid.locked


def test_hop_limit_zero_and_exact(tree):
    assert tree.leaf.depth == 3
    for h in (0, 1, 2):
        with pytest.raises(HopLimitExceededError, match=f"hop_limit={h}"):
            tree.leaf.tf_to_WCS(hop_limit=h)
        with pytest.raises(HopLimitExceededError, match=f"hop_limit={h}"):
            tree.mid.lock(hop_limit=h) if h < 2 else tree.leaf.lock(hop_limit=h)
    assert not tree.mid.locked and not tree.leaf.locked
    np.testing.assert_array_equal(tree.leaf.tf_to_WCS(hop_limit=np.int64(3)), tree.leaf.tf_to_WCS())
    # hop_limit 0: a WCS handle and a locked node succeed.
    np.testing.assert_array_equal(Coordsys(traits=tree.tr).tf_to_WCS(hop_limit=0),
                                  tree.tr.identity())
    np.testing.assert_array_equal(tree.side.tf_to_WCS(hop_limit=0), tree.side.tf_to_WCS())


# -- re-parenting ---------------------------------------------------------------------

@pytest.mark.parametrize("keep_world", [False, True])
def test_set_parent_cycles_refused(tree, keep_world):
    for cs, p in [(tree.root, tree.root), (tree.root, tree.leaf), (tree.root, tree.mid),
                  (tree.mid, tree.leaf), (tree.leaf, tree.leaf),
                  (tree.root, tree.leaf.linked_copy())]:
        with pytest.raises(ValueError, match="cycle"):
            cs.set_parent(p, keep_world=keep_world)


@pytest.mark.parametrize("bad", ["root", 5, 1.0, [None], traits.Rigid3, np.eye(4)],
                         ids=["str", "int", "float", "list", "traits", "array"])
def test_set_parent_wrong_type(tree, bad):
    with pytest.raises(TypeError, match="parent must be a Coordsys or WCS"):
        tree.leaf.set_parent(bad)


def test_set_parent_across_traits(tree):
    other = next(t for t in TRAITS if t is not tree.tr)
    foreign = Coordsys(WCS, random_tf(other, 0), traits=other)
    for p in (foreign, Coordsys(traits=other)):
        for keep in (False, True):
            with pytest.raises(TypeError, match="cannot re-parent"):
                tree.leaf.set_parent(p, keep_world=keep)


def test_wcs_handle_cannot_move_or_reparent(tree):
    w = Coordsys(traits=tree.tr)
    with pytest.raises(ValueError, match="WCS handle"):
        w.tf = random_tf(tree.tr, 0)
    with pytest.raises(ValueError, match="WCS handle"):
        w.set_parent(tree.root)
    with pytest.raises(ValueError, match="WCS handle"):
        w.name = "x"
    assert w.is_wcs and w.parent is None


# -- constructor ----------------------------------------------------------------------

def test_constructor_bad_arguments(tree):
    tf = random_tf(tree.tr, 0)
    other = next(t for t in TRAITS if t is not tree.tr)
    with pytest.raises(TypeError, match="parent must be a Coordsys or WCS, got str"):
        Coordsys("root", tf)
    with pytest.raises(TypeError, match="parent must be a Coordsys or WCS, got ndarray"):
        Coordsys(np.eye(4))
    with pytest.raises(TypeError, match="traits must be a ninpos.traits.Traits, got str"):
        Coordsys(WCS, tf, traits="Rigid3")
    with pytest.raises(TypeError, match="does not match the parent's traits"):
        Coordsys(tree.root, tf, traits=other)
    with pytest.raises(TypeError, match="name must be a str or None, got int"):
        Coordsys(tree.root, tf, name=3)
    with pytest.raises(TypeError, match="name must be a str or None, got bytes"):
        tree.leaf.name = b"x"
    with pytest.raises(ValueError, match="no backend to hold a name"):
        Coordsys(WCS, name="x")
    with pytest.raises(TypeError, match="Traits cannot be created"):
        Traits()


# -- mapCS and CoordTf ----------------------------------------------------------------

@pytest.mark.parametrize("bad", ["a", 3, None.__class__, np.eye(4), traits.Rigid3],
                         ids=["str", "int", "type", "array", "traits"])
def test_mapcs_wrong_types(tree, bad):
    with pytest.raises(TypeError, match="must be a Coordsys or WCS"):
        mapCS(tree.leaf, bad)
    with pytest.raises(TypeError, match="must be a Coordsys or WCS"):
        mapCS(bad, tree.leaf)
    with pytest.raises(TypeError, match="must be a Coordsys or WCS"):
        tree.leaf.origin_to(bad)


def test_mapcs_across_traits(tree):
    other = next(t for t in TRAITS if t is not tree.tr)
    foreign = Coordsys(WCS, random_tf(other, 0), traits=other)
    with pytest.raises(TypeError, match="cannot map: mismatched traits"):
        mapCS(tree.leaf, foreign)
    with pytest.raises(TypeError, match="cannot map: mismatched traits"):
        mapCS(Coordsys(traits=other), tree.leaf)


def bad_quantities(tr):
    d = tr.quantity_shape[0]
    return [
        (np.zeros(d + 1), ValueError, r"must have shape"),
        (np.zeros((2, d, 1)), ValueError, r"shape"),
        (np.zeros(d, complex), TypeError, r"real numeric"),
        (np.zeros(d, object), TypeError, r"real numeric"),
        (np.zeros(d, np.longdouble), TypeError, r"got dtype float128 \(integer"),
        (["a"] * d, TypeError, r"real numeric"),
        (None, TypeError, r"real numeric"),
        ("xyz", TypeError, r"real numeric"),
    ]


ALL_BAD_Q = [(tr, *c) for tr in TRAITS for c in bad_quantities(tr)]


@pytest.mark.parametrize("tr, q, exc, match", ALL_BAD_Q,
                         ids=[f"{c[0].name}-{i}" for i, c in enumerate(ALL_BAD_Q)])
def test_bad_quantities(tr, q, exc, match):
    t = Tree(tr)
    before = t.state()
    tf = mapCS(t.leaf, t.side)
    for call in (lambda: tf(q), lambda: tf(q, vector=True), lambda: tf.inverse()(q),
                 lambda: tr.apply(tr.identity(), q), lambda: tr.validate_quantity(q)):
        with pytest.raises(exc, match=match):
            call()
    if q is not None:   # None is the zero quantity of a value
        for call in (lambda: CoordValue(t.leaf, q), lambda: t.leaf.point(q),
                     lambda: t.leaf.vector(q)):
            with pytest.raises(exc, match=match):
                call()
    assert t.state() == before


def test_coordtf_misuse(tree):
    ab = mapCS(tree.leaf, tree.side)
    ca = mapCS(tree.root, tree.leaf)
    v_elsewhere = CoordValue(tree.mid, tree.tr.zero())
    with pytest.raises(ValueError, match="not in the source"):
        ab(v_elsewhere)
    with pytest.raises(TypeError, match="CoordValue carries its own kind"):
        ab(CoordValue(tree.leaf), vector=True)
    with pytest.raises(TypeError, match="not coordinate systems"):
        ab(tree.leaf)
    with pytest.raises(TypeError, match="not coordinate systems"):
        ab(WCS)
    with pytest.raises(ValueError, match="cannot compose"):
        ab @ mapCS(tree.side, tree.root)
    with pytest.raises(TypeError, match=r"not a matrix: use t\(x\)"):
        ab @ "x"
    with pytest.raises(TypeError, match="made by mapCS"):
        CoordTf()
    np.testing.assert_allclose((ab @ ca).tf, mapCS(tree.root, tree.side).tf, atol=1e-12)
    # World handles of two traits are equal to each other, but not composable.
    other = next(t for t in TRAITS if t is not tree.tr)
    foreign = Coordsys(WCS, random_tf(other, 0), traits=other)
    with pytest.raises(TypeError, match="cannot compose: mismatched traits"):
        mapCS(Coordsys(traits=tree.tr), tree.leaf) @ mapCS(foreign, WCS)


def test_coordvalue_misuse(tree):
    other = next(t for t in TRAITS if t is not tree.tr)
    foreign = Coordsys(WCS, random_tf(other, 0), traits=other)
    p = tree.leaf.point()
    with pytest.raises(TypeError, match="must be a Coordsys or WCS, got str"):
        CoordValue("leaf")
    with pytest.raises(TypeError, match="must be a Coordsys or WCS, got NoneType"):
        CoordValue(None)
    with pytest.raises(TypeError, match="point \\+ point"):
        p + tree.side.point()
    with pytest.raises(TypeError, match="cannot combine values: mismatched traits"):
        p - foreign.point()
    with pytest.raises(TypeError, match="cannot map: mismatched traits"):
        p.to(foreign)
    with pytest.raises(TypeError, match="-point"):
        p.__neg__()
    with pytest.raises(TypeError, match="point \\* scalar"):
        p * 2.0


# -- objects made without their constructor, corrupt pickles -------------------------

def test_coordtf_new_without_init_is_safe():
    # Regression: __new__ alone left None ends that the methods dereferenced.
    t = CoordTf.__new__(CoordTf)
    np.testing.assert_array_equal(t.tf, np.eye(4))
    np.testing.assert_array_equal(t([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    assert t.src == WCS and t.dst == WCS
    np.testing.assert_array_equal(t.inverse().tf, np.eye(4))
    np.testing.assert_array_equal((t @ t).tf, np.eye(4))
    assert "WCS" in repr(t)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(t)).tf, np.eye(4))


def test_coordsys_new_without_init_is_a_world_handle():
    cs = Coordsys.__new__(Coordsys)
    assert cs.is_wcs and cs == WCS
    np.testing.assert_array_equal(cs.tf_to_WCS(), np.eye(4))
    assert copy.copy(cs) == WCS and copy.deepcopy(cs) == WCS


def test_corrupt_pickles_raise():
    from ninpos._coordsys import _restore_handle
    from ninpos._node import _restore_node

    good = Coordsys(WCS, random_tf(traits.Rigid3, 0))
    node_args = good.__reduce__()[1][2][0].__reduce__()[1]
    # Regression: an out-of-range traits id was used as an unchecked index.
    for kind in (-1, 4, 99, 2**31 - 1):
        with pytest.raises(ValueError, match="corrupt pickled ninpos handle"):
            _restore_handle(Coordsys, kind, [])
        with pytest.raises(ValueError, match="corrupt pickled ninpos node"):
            _restore_node(kind, *node_args[1:])
    with pytest.raises(ValueError, match="corrupt pickled ninpos handle"):
        _restore_handle(int, 0, [])
    rigid2 = _restore_node(3, *node_args[1:])
    with pytest.raises(ValueError, match="mixed traits"):
        _restore_handle(Coordsys, 0, [rigid2])
    with pytest.raises(TypeError):
        _restore_handle(Coordsys, 0, ["not a node"])
    with pytest.raises(ValueError, match="corrupt pickled ninpos node"):
        _restore_node(0, b"short", None, None, None)
    with pytest.raises(ValueError, match="bad lock cache"):
        _restore_node(0, node_args[1], None, b"x", None)
    with pytest.raises(TypeError, match="name is not a str"):
        _restore_node(0, node_args[1], 5, None, None)


def test_with_nesting_limit_is_an_error_not_a_corruption(tree):
    import contextlib

    cs = tree.mid
    with contextlib.ExitStack() as stack:
        for _ in range(31):
            stack.enter_context(cs)
        with pytest.raises(RuntimeError, match="nest at most 31 deep"):
            cs.__enter__()
        assert cs.locked
    assert not cs.locked
    # A stray __exit__ with nothing entered does nothing.
    assert cs.__exit__(None, None, None) is False
    assert not cs.locked


# --------------------------------------------------------------------------- #
# ninpos.transforms: every helper, single and stacked, with bad input.  The
# dtype rule is the library's (integer, float32, float64 accepted); a rejected
# call leaves its (read-only) arguments unchanged.
# --------------------------------------------------------------------------- #

from ninpos import transforms as _tr  # noqa: E402

_TF1 = np.eye(4)
_TF1[:3, 3] = [1.0, 2.0, 3.0]
_TFN = np.stack([_TF1, _TF1, _TF1])

#: helper name -> (call taking the value under test, a good single, a good stack)
TRANSFORM_ARGS = {
    "translation": (lambda x: _tr.translation(x), np.zeros(3), np.zeros((3, 3))),
    "from_rotvec": (lambda x: _tr.from_rotvec(x), np.zeros(3), np.zeros((3, 3))),
    "from_rotvec-t": (lambda x: _tr.from_rotvec(np.zeros(3), x), np.zeros(3), np.zeros((3, 3))),
    "from_quaternion": (lambda x: _tr.from_quaternion(x), np.array([0.0, 0, 0, 1]),
                        np.tile([0.0, 0, 0, 1], (3, 1))),
    "from_euler": (lambda x: _tr.from_euler("xyz", x), np.zeros(3), np.zeros((3, 3))),
    "from_euler-1": (lambda x: _tr.from_euler("z", x), np.zeros(1), np.zeros((3, 1))),
    "from_rotation": (lambda x: _tr.from_rotation(x), np.eye(3), np.stack([np.eye(3)] * 3)),
    "about_axis-angle": (lambda x: _tr.about_axis([0, 0, 1], x), np.zeros(()), np.zeros(3)),
    "about_axis-t": (lambda x: _tr.about_axis([0, 0, 1], 0.0, x), np.zeros(3), np.zeros((3, 3))),
    "as_quaternion": (lambda x: _tr.as_quaternion(x), _TF1, _TFN),
    "as_rotvec": (lambda x: _tr.as_rotvec(x), _TF1, _TFN),
    "as_euler": (lambda x: _tr.as_euler(x, "zyx"), _TF1, _TFN),
    "rotation_part": (lambda x: _tr.rotation_part(x), _TF1, _TFN),
    "translation_part": (lambda x: _tr.translation_part(x), _TF1, _TFN),
    "orthonormalize": (lambda x: _tr.orthonormalize(x), _TF1, _TFN),
    "invert": (lambda x: _tr.invert(x), _TF1, _TFN),
    "compose": (lambda x: _tr.compose(_TF1, x), _TF1, _TFN),
}
_BAD_DTYPES = [np.complex128, np.bool_, np.float16, np.longdouble, object, "U3"]


def _frozen(a):
    a = np.array(a)
    a.flags.writeable = False
    return a


@pytest.mark.parametrize("stack", [False, True], ids=["single", "stack"])
@pytest.mark.parametrize("name", list(TRANSFORM_ARGS))
def test_transforms_good_dtypes_are_converted_exactly(name, stack):
    call, single, many = TRANSFORM_ARGS[name]
    good = many if stack else single
    ref = call(good)
    for dt in (np.int32, np.float32, ">f8"):
        np.testing.assert_array_equal(call(good.astype(dt)), ref)
    if good.ndim >= 2:
        np.testing.assert_array_equal(call(np.asfortranarray(good)), ref)
    np.testing.assert_array_equal(call(good.tolist()), ref)


@pytest.mark.parametrize("dtype", _BAD_DTYPES, ids=str)
@pytest.mark.parametrize("stack", [False, True], ids=["single", "stack"])
@pytest.mark.parametrize("name", list(TRANSFORM_ARGS))
def test_transforms_bad_dtypes_raise_type_error(name, stack, dtype):
    call, single, many = TRANSFORM_ARGS[name]
    bad = _frozen((many if stack else single).astype(dtype))
    before = bad.copy()
    with pytest.raises(TypeError, match="must be a real numeric array, got dtype"):
        call(bad)
    np.testing.assert_array_equal(bad, before)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("stack", [False, True], ids=["single", "stack"])
@pytest.mark.parametrize("name", list(TRANSFORM_ARGS))
def test_transforms_non_finite_raise(name, stack, value):
    call, single, many = TRANSFORM_ARGS[name]
    bad = (many if stack else single).astype(float)
    bad.flat[bad.size // 2 if stack else 0] = value
    bad = _frozen(bad)
    before = bad.copy()
    with pytest.raises(ValueError, match="contains NaN or inf"):
        call(bad)
    np.testing.assert_array_equal(bad, before)


@pytest.mark.parametrize("name", list(TRANSFORM_ARGS))
def test_transforms_wrong_shapes_raise(name):
    call, single, many = TRANSFORM_ARGS[name]
    # One more column than the single value, or (2, 2) for scalar-like angles.
    wider = (np.zeros((2, 2)) if single.shape in ((), (1,))
             else np.zeros(single.shape[:-1] + (single.shape[-1] + 1,)))
    for bad in (np.zeros((2, 2, 2, 2)), wider):
        with pytest.raises(ValueError, match="must (have shape|be a float or have shape)"):
            call(_frozen(bad))


@pytest.mark.parametrize("name", ["from_rotvec", "from_quaternion", "from_euler",
                                  "from_rotation", "about_axis-angle"])
def test_transforms_stacks_that_do_not_broadcast_raise(name):
    call, _single, many = TRANSFORM_ARGS[name]
    two_t = np.zeros((2, 3))
    calls = {
        "from_rotvec": lambda: _tr.from_rotvec(many, two_t),
        "from_quaternion": lambda: _tr.from_quaternion(many, two_t),
        "from_euler": lambda: _tr.from_euler("xyz", many, two_t),
        "from_rotation": lambda: _tr.from_rotation(many, two_t),
        "about_axis-angle": lambda: _tr.about_axis([0, 0, 1], many, two_t),
    }
    with pytest.raises(ValueError, match=r"holds 3 items and t holds 2: the stacks do not "
                                         r"broadcast"):
        calls[name]()


def test_transforms_zero_quaternion_axis_and_singular_raise():
    quats = _frozen(np.array([[0.0, 0, 0, 1], [0.0, 0, 0, 0]]))
    with pytest.raises(ValueError, match=r"^q\[1\] has zero norm; it does not represent"):
        _tr.from_quaternion(quats)
    with pytest.raises(ValueError, match="^q has zero norm"):
        _tr.from_quaternion([0, 0, 0, 0], scalar_first=True)
    with pytest.raises(ValueError, match="^axis has zero norm"):
        _tr.about_axis(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match=r"^tf\[1\] is singular"):
        _tr.invert(np.stack([np.eye(4), np.diag([1.0, 1.0, 0.0, 1.0])]))
    for call in (_tr.from_euler, _tr.as_euler):
        with pytest.raises(TypeError, match="seq must be a str"):
            call(b"xyz", np.zeros(3)) if call is _tr.from_euler else call(np.eye(4), b"xyz")
    with pytest.raises(TypeError, match="needs at least one transform"):
        _tr.compose()
    with pytest.raises(TypeError, match="obj must be a SciPy Rotation"):
        _tr.from_scipy([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]])
