"""One rule for ``out=`` arrays and one for array inputs, in every public call
(docs/design.md, "Errors and status codes").

``out=``: not an ndarray raises ``TypeError``; another shape or dtype, a
byte-swapped, read-only or non-C-contiguous array raises ``ValueError``.
Array inputs: float16, longdouble, complex, bool, object and strings raise
``TypeError``; a ragged nested sequence ``ValueError``.  Each message starts
with the argument's name, nothing is written into ``out`` and the tree or
model is unchanged.
"""

import pickle
from pathlib import Path

import numpy as np
import pytest

import ninpos
from ninpos import WCS, Coordsys, Frames, load_urdf, mapCS, tf_series, transforms

ARM = Path(ninpos.__file__).parent / "data" / "arm.urdf"


def world():
    """A Frames with a moving frame ``a`` (samples at 0 and 1) and ``b`` under it."""
    fr = Frames()
    fr.set("a", "world", transforms.translation([0.0, 0.0, 0.0]), stamp=0.0)
    fr.set("a", "world", transforms.translation([1.0, 0.0, 0.0]), stamp=1.0)
    fr.set("b", "a", transforms.from_euler("z", 0.3, [0.0, 1.0, 0.0]))
    return fr


def state(obj):
    """Everything a rejected call must leave as it was (the pickled state)."""
    return pickle.dumps(obj)


# (id, make the object, call(obj, out), shape of a good out)
OUT_CALLS = [
    ("Coordsys.tf_to_WCS", world, lambda fr, out: fr["b"].tf_to_WCS(out=out), (4, 4)),
    ("Coordsys.tf_from_WCS", world, lambda fr, out: fr["b"].tf_from_WCS(out=out), (4, 4)),
    ("tf_series", world, lambda fr, out: tf_series(fr["b"], WCS, [0.0, 0.5, 1.0], out=out),
     (3, 4, 4)),
    ("Frames.lookup_series", world,
     lambda fr, out: fr.lookup_series("world", "b", [0.0, 0.5], out=out), (2, 4, 4)),
    ("Frames.poses", world, lambda fr, out: fr.poses(out=out), (3, 4, 4)),
    ("Frames.poses-names", world, lambda fr, out: fr.poses(names=["b"], out=out), (1, 4, 4)),
    ("Frames.poses-stamp", world, lambda fr, out: fr.poses(stamp=0.5, out=out), (3, 4, 4)),
    ("Model.poses", lambda: load_urdf(ARM), lambda m, out: m.poses(np.zeros(m.nq), out=out),
     None),
    ("Model.jacobian", lambda: load_urdf(ARM),
     lambda m, out: m.jacobian(m.joints[-1].child, np.zeros(m.nq), out=out), None),
]


def good_shape(obj, call, shape):
    return call(obj, None).shape if shape is None else shape


def bad_outs(shape):
    """(out, exception, message) for a call whose result has ``shape``."""
    wrong = shape[:-1] + (shape[-1] + 1,)
    swapped = np.full(shape, 7.0, dtype=">f8" if np.little_endian else "<f8")
    readonly = np.full(shape, 7.0)
    readonly.flags.writeable = False
    strided = np.full(shape + (2,), 7.0)[..., 0]
    return [
        ("list", np.full(shape, 7.0).tolist(), TypeError, r"^out must be a numpy\.ndarray"),
        ("matrix-like", memoryview(np.full(shape, 7.0)), TypeError,
         r"^out must be a numpy\.ndarray"),
        ("shape", np.full(wrong, 7.0), ValueError, r"^out must be a float64 array of shape"),
        ("float32", np.full(shape, 7.0, dtype=np.float32), ValueError,
         r"^out must be a float64 array of shape"),
        ("byteswapped", swapped, ValueError, r"^out must be a float64 array of shape"),
        ("read-only", readonly, ValueError, r"^out is read-only"),
        ("strided", strided, ValueError, r"^out must be C-contiguous"),
    ]


@pytest.mark.parametrize(("make", "call", "shape"), [c[1:] for c in OUT_CALLS],
                         ids=[c[0] for c in OUT_CALLS])
def test_every_out_argument_follows_one_rule(make, call, shape):
    obj = make()
    shape = good_shape(obj, call, shape)
    before = state(obj)
    good = np.full(shape, 7.0)
    assert call(obj, good) is good and not (good == 7.0).all()
    for what, out, exc, match in bad_outs(shape):
        kept = np.array(out, copy=True) if isinstance(out, np.ndarray) else None
        with pytest.raises(exc, match=match):
            call(obj, out)
        if kept is not None:
            np.testing.assert_array_equal(out, kept, err_msg=what)
        assert state(obj) == before, what


def test_cloud_out_follows_the_rule_with_the_input_dtype():
    """A cloud's ``out`` has the input's dtype (float32 stays float32) and any
    strides (an in-place map writes into the input); the rest is the rule."""
    fr = world()
    t = mapCS(fr["b"], WCS)
    x = np.zeros((5, 3))
    strided = np.full((5, 3, 2), 7.0)[..., 0]
    assert t(x, out=strided) is strided
    readonly = np.full((5, 3), 7.0)
    readonly.flags.writeable = False
    for out, exc, match in [(np.full((5, 3), 7.0).tolist(), TypeError, r"^out must be a numpy"),
                            (np.full((5, 4), 7.0), ValueError, r"^out must have the shape"),
                            (np.full((5, 3), 7.0, np.float32), ValueError, r"^out must have the "
                                                                          r"dtype"),
                            (readonly, ValueError, r"^out is read-only")]:
        with pytest.raises(exc, match=match):
            t(x, out=out)
        if isinstance(out, np.ndarray):
            np.testing.assert_array_equal(out, 7.0)


BAD_ARRAYS = [
    ("float16", lambda a: np.asarray(a, dtype=np.float16), TypeError,
     r"must be a real numeric array, got dtype float16"),
    ("longdouble", lambda a: np.asarray(a, dtype=np.longdouble), TypeError,
     r"must be a real numeric array, got dtype (float128|longdouble|float64)"),
    ("complex", lambda a: np.asarray(a, dtype=complex), TypeError,
     r"must be a real numeric array, got dtype complex128"),
    ("bool", lambda a: np.ones(np.shape(a), dtype=bool), TypeError,
     r"must be a real numeric array, got dtype bool"),
    ("object", lambda a: np.asarray(a, dtype=object), TypeError,
     r"must be a real numeric array, got dtype object"),
    ("strings", lambda a: np.asarray(a).astype(str), TypeError,
     r"must be a real numeric array, got dtype <U"),
    ("ragged", lambda a: [[0.0, 1.0], [2.0]], ValueError,
     r"must be a rectangular numeric array"),
]

# (id, make the object, call(obj, x), a good x (None: a model's q), the name in messages)
ARRAY_CALLS = [
    ("Traits.validate", lambda: ninpos.Rigid3, lambda t, x: t.validate(x), np.eye(4), "tf"),
    ("Coordsys.tf", world, lambda fr, x: setattr(fr["b"], "tf", x), np.eye(4), "tf"),
    ("Coordsys", world, lambda fr, x: Coordsys(fr["b"], x), np.eye(4), "tf"),
    ("Coordsys.set_tf", world, lambda fr, x: fr["a"].set_tf(x, stamp=2.0), np.eye(4), "tf"),
    ("Frames.set", world, lambda fr, x: fr.set("c", "b", x), np.eye(4), "tf"),
    ("Frames.set_series-stamps", world,
     lambda fr, x: fr.set_series("c", "b", x, np.stack([np.eye(4)] * 2)), [0.0, 1.0],
     "set_tf_series: stamps"),
    ("Frames.set_series-tfs", world,
     lambda fr, x: fr.set_series("c", "b", [0.0, 1.0], x), np.stack([np.eye(4)] * 2),
     "set_tf_series: tfs"),
    ("tf_series", world, lambda fr, x: tf_series(fr["b"], WCS, x), [0.0, 1.0], "stamps"),
    ("Frames.lookup_series", world, lambda fr, x: fr.lookup_series("world", "b", x),
     [0.0, 1.0], "stamps"),
    ("transforms.translation", lambda: None, lambda _, x: transforms.translation(x),
     [1.0, 2.0, 3.0], "t"),
    ("transforms.from_rotation", lambda: None, lambda _, x: transforms.from_rotation(x),
     np.eye(3), "R"),
    ("transforms.invert", lambda: None, lambda _, x: transforms.invert(x), np.eye(4), "tf"),
    ("transforms.to_scipy", lambda: None, lambda _, x: transforms.to_scipy(x), np.eye(4),
     "tf"),
    ("transforms.interpolate", lambda: None,
     lambda _, x: transforms.interpolate(x, np.eye(4), 0.5), np.eye(4), "tf0"),
    ("transforms.interpolate-s", lambda: None,
     lambda _, x: transforms.interpolate(np.eye(4), np.eye(4), x), [0.25, 0.5], "s"),
    ("Coordsys.point", world, lambda fr, x: fr["b"].point(x), [1.0, 2.0, 3.0], "q"),
    ("CoordTf-quantity", world, lambda fr, x: mapCS(fr["b"], WCS)(x), [1.0, 2.0, 3.0], "x"),
    ("CoordTf-array", world, lambda fr, x: mapCS(fr["b"], WCS)(x), np.zeros((2, 3)), "x"),
    ("Coordsys.cloud", world, lambda fr, x: fr["b"].cloud(x), np.zeros((2, 3)), "array"),
    ("Joint-origin", lambda: None,
     lambda _, x: ninpos.Joint("j", "fixed", "a", "b", x, [1, 0, 0], 0, 0, None), np.eye(4),
     "origin"),
    ("Model.set_q", lambda: load_urdf(ARM), lambda m, x: m.set_q(x), None, "q"),
    ("Model.poses", lambda: load_urdf(ARM), lambda m, x: m.poses(x), None, "q"),
]


@pytest.mark.parametrize(("make", "call", "good", "name"), [c[1:] for c in ARRAY_CALLS],
                         ids=[c[0] for c in ARRAY_CALLS])
@pytest.mark.parametrize(("bad", "exc", "match"), [b[1:] for b in BAD_ARRAYS],
                         ids=[b[0] for b in BAD_ARRAYS])
def test_every_array_argument_follows_one_rule(make, call, good, name, bad, exc, match):
    obj = make()
    if good is None:
        good = np.zeros(obj.nq)
    if bad is BAD_ARRAYS[1][1] and np.dtype(np.longdouble) == np.dtype(np.float64):
        pytest.skip("longdouble is float64 on this platform: nothing to refuse")
    try:
        call(obj, good)      # the good value is accepted (a fresh object below)
    except ImportError as e:
        # to_scipy with a SciPy older than 1.16 (no RigidTransform): the
        # input is still checked first, below.
        if "RigidTransform" not in str(e):
            raise
    obj = make()
    before = state(obj)
    with pytest.raises(exc, match="^" + name.replace("[", r"\[") + " " + match):
        call(obj, bad(good))
    assert state(obj) == before
