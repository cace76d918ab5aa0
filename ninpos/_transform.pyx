# cython: language_level=3
"""Transforms between two coordinate systems: ``mapCS`` and ``CoordTf``."""

from libc.string cimport memcpy

import numpy as np

from ninpos._coordsys cimport (
    Coordsys,
    as_coordsys,
    as_hop_limit,
    coordsys_linked,
    coordsys_map,
    coordsys_traits,
    ends_kind,
)
from ninpos._kernels cimport (
    POS_OK,
    tf_apply_point,
    tf_apply_vector,
    tf_compose,
    tf_identity,
    tf_invert,
)
from ninpos._cloud cimport cloud_input, cloud_map
from ninpos.traits cimport Traits, traits_of_kind

from copy import deepcopy

from ninpos._coordsys import WCS, WCS_t
from ninpos._dask import is_dask, map_dask

__all__ = ["mapCS", "CoordTf", "Mapping"]

cdef extern from *:
    const long POS_OFFSET_DEFAULT_HOP_LIMIT

cdef Coordsys _WCS_RIGID3 = Coordsys()


def mapCS(a, b, hop_limit=POS_OFFSET_DEFAULT_HOP_LIMIT):
    """The transform from ``a`` to ``b``, computed now (a snapshot).

    Walks both coordinate systems up only to their lowest common ancestor
    (as tf2 does: fewer operations, and no precision lost to a far-away
    world origin).  Each side counts its own hops up to the ancestor, or to a
    locked node below it, which ends that side's walk at its cached world
    transform.

    Parameters
    ----------
    a, b : Coordsys or WCS
        Source and destination; they must share traits.
    hop_limit : int, optional
        Most hops allowed on each side.

    Returns
    -------
    CoordTf
        Maps coordinates in ``a`` to coordinates in ``b``.

    Raises
    ------
    TypeError
        ``a`` and ``b`` have different traits, or are not coordinate systems.
    HopLimitExceededError
        A side needed more than ``hop_limit`` hops.

    Examples
    --------
    >>> from ninpos import Coordsys, WCS, mapCS, transforms
    >>> base = Coordsys(WCS, transforms.translation([5.0, 0.0, 0.0]))
    >>> left = Coordsys(base, transforms.translation([0.0, 1.0, 0.0]))
    >>> right = Coordsys(base, transforms.translation([0.0, -1.0, 0.0]))
    >>> mapCS(left, right)([0.0, 0.0, 0.0])
    array([0., 2., 0.])
    """
    # No tuple and no Python method calls on this path: at small depths the
    # call overhead, not the walk, is the cost.
    cdef int kind = ends_kind(a, b)
    cdef Coordsys src = as_coordsys(a, "a", kind)
    cdef Coordsys dst = as_coordsys(b, "b", kind)
    cdef CoordTf t = CoordTf.__new__(CoordTf)
    coordsys_map(src, dst, as_hop_limit(hop_limit), t.m)
    t._src = coordsys_linked(src)
    t._dst = coordsys_linked(dst)
    return t


cdef CoordTf coordtf_new(Coordsys src, Coordsys dst, const double* m):
    cdef CoordTf t = CoordTf.__new__(CoordTf)
    memcpy(t.m, m, 16 * sizeof(double))
    t._src = src
    t._dst = dst
    return t


cdef class Mapping:
    """Base of ``CoordTf`` and ``Bridge``: a transform from ``src`` to ``dst``.

    Subclasses decide what "the transform" is through ``current()``: a
    snapshot returns it as computed, a bridge first brings it up to date.
    """

    def __cinit__(self):
        # ``__new__`` alone skips every constructor: make that object a valid
        # identity from the world to the world of Rigid3, never a NULL end
        # dereferenced by the methods.  (Cheap: no allocation.)
        self._src = _WCS_RIGID3
        self._dst = _WCS_RIGID3
        tf_identity(self.m)

    cdef const double* current(self) except NULL:
        return self.m

    # ``t @ ndarray`` raises rather than letting NumPy multiply raw matrices;
    # ``np.asarray(t)`` still gives the matrix.
    __array_ufunc__ = None

    @property
    def tf(self):
        """The transform, as the traits' ``tf_data_type`` (a new array)."""
        return coordsys_traits(self._src).tf_from_c(self.current(), None)

    @property
    def src(self):
        """The source coordinate system (a linked copy)."""
        return self._src

    @property
    def dst(self):
        """The destination coordinate system (a linked copy)."""
        return self._dst

    @property
    def traits(self):
        return coordsys_traits(self._src)

    def __array__(self, dtype=None, copy=None):
        a = self.tf
        return a if dtype is None else a.astype(dtype, copy=False)

    def __call__(self, x, *, vector=False, out=None):
        """Map ``x`` from ``src`` to ``dst``.

        Parameters
        ----------
        x : array_like, CoordValue or CoordCloud
            A raw quantity of the traits' ``quantity_shape``, a raw ``(N, d)``
            array of them (float32 or float64, any strides; integers are
            converted to float64), or a ``CoordValue`` or ``CoordCloud`` in
            ``src`` (which carries its own kind).  A ``dask.array.Array`` of
            shape ``(N, d)`` (or a cloud holding one) maps lazily: see
            ``ninpos._dask``.
        vector : bool, optional
            For raw input: map free vectors (rotation only, no translation).
        out : ndarray, optional
            For arrays and clouds: an ``(N, d)`` writeable array of the input's
            dtype to write into (any strides); it may be the input array itself
            (in place).

        Returns
        -------
        ndarray, CoordValue or CoordCloud
            Same kind as ``x``, expressed in ``dst``; an array result has the
            input's dtype.

        Raises
        ------
        ValueError
            ``x`` is a value or cloud in another coordinate system than
            ``src``, has the wrong shape, or ``out`` is unsuitable (read-only,
            wrong dtype or shape, overlapping the input without being it).
        TypeError
            ``x`` has an unsupported dtype, or ``vector=`` was given with a
            value or cloud.
        """
        return map_through(self.current(), self._src, self._dst, x, vector, out)


cdef class CoordTf(Mapping):
    """A snapshot of the transform from ``src`` to ``dst`` (see ``mapCS``).

    ``t(x)`` maps a raw quantity, a raw ``(N, d)`` array, or a ``CoordValue``
    or ``CoordCloud`` in ``src``, to ``dst``;
    ``t.inverse()`` maps back; ``t_bc @ t_ab`` composes.

    A ``CoordTf`` pickles to its matrix and two stand-ins for its ends, never
    their trees, so a snapshot of a 10,000-deep chain pickles to a few hundred
    bytes.  An unpickled ``CoordTf`` maps exactly as the original; its ends
    are detached stand-ins: each a new coordinate system directly under the
    world, at the end's world pose when pickled, with its name and traits
    (``WCS`` stays ``WCS``).  They belong to that transform alone, so two
    transforms unpickled together no longer compose by their ends (compose
    first, then pickle).  ``copy.deepcopy`` keeps the ends linked to the
    cloned trees instead.
    """

    def __init__(self, *args, **kwargs):
        raise TypeError("CoordTf is made by mapCS(a, b) or Bridge.snapshot()")

    def inverse(self):
        """The transform from ``dst`` to ``src``."""
        cdef double m[16]
        if tf_invert(m, self.m, self._src._kind) != POS_OK:
            raise ValueError("CoordTf.inverse: the transform is singular")
        return coordtf_new(self._dst, self._src, m)

    def __matmul__(self, other):
        """``t_bc @ t_ab`` is the transform from a to c."""
        if not isinstance(other, CoordTf):
            return NotImplemented
        cdef CoordTf ab = <CoordTf>other
        if not (ab._dst == self._src):
            raise ValueError(f"cannot compose: the right operand maps to {ab._dst!r}, "
                             f"the left one maps from {self._src!r}")
        if ab._src._kind != self._src._kind:
            raise TypeError("cannot compose transforms of different traits")
        cdef double m[16]
        tf_compose(m, self.m, ab.m)
        return coordtf_new(ab._src, self._dst, m)

    def __reduce__(self):
        # The matrix and two small stand-ins for the ends, never their trees:
        # see _restore_coordtf.
        return (_restore_coordtf, (self._src._kind, self.tf, _standin(self._src),
                                   _standin(self._dst)))

    def __copy__(self):
        return self    # immutable

    def __deepcopy__(self, memo):
        # The ends' trees are cloned (memo-aware), as Coordsys deep copies are.
        return coordtf_new(deepcopy(self._src, memo), deepcopy(self._dst, memo), self.m)

    def __repr__(self):
        return f"<CoordTf {self._src!r} -> {self._dst!r}>"


def _standin(Coordsys cs):
    # An end as (name, world pose now), or None for the world.
    if cs.node is None:
        return None
    return (cs.name, cs.tf_to_WCS(hop_limit=2**62))


def _restore_coordtf(int kind, tf, src, dst):
    """Unpickle a snapshot: its matrix, and detached ends.

    Each end comes back as a new coordinate system directly under the world,
    at the end's world pose when it was pickled, with its name and traits (the
    world stays the world).  Only the matrix maps: a worker mapping blocks
    needs nothing else, and the pickle stays a few hundred bytes however deep
    the trees.  The stand-ins belong to this transform alone.
    """
    if kind < 0 or kind > 3:
        raise ValueError("corrupt pickled ninpos CoordTf")
    cdef Traits tr = traits_of_kind(kind)
    ends = [Coordsys(WCS, e[1], traits=tr, name=e[0]) if e is not None
            else Coordsys(WCS, traits=tr) for e in (src, dst)]
    cdef double m[16]
    tr.tf_to_c(tf, m, "tf")
    return coordtf_new(ends[0], ends[1], m)


cdef object map_rows(const double* m, Coordsys src, Coordsys dst, object a, bint vector,
                     object out):
    # A dask array maps lazily, block by block, through a snapshot taken now.
    if not isinstance(a, np.ndarray) and is_dask(a):
        return map_dask(coordtf_new(src, dst, m), a, vector, out)
    return cloud_map(m, src._kind, a, vector, out)


cdef object map_through(const double* m, Coordsys src, Coordsys dst, object x,
                        bint vector, object out=None):
    """Map a raw quantity, a raw (N, d) array, a CoordValue or a CoordCloud in
    ``src`` through ``m`` into ``dst``."""
    from ninpos.values import CoordCloud, CoordValue
    cdef Traits tr = coordsys_traits(src)
    cdef double p[3]
    if isinstance(x, CoordValue):
        if vector:
            raise TypeError("vector= applies to raw quantities; a CoordValue carries its "
                            "own kind")
        if out is not None:
            raise TypeError("out= applies to arrays and clouds, not to a CoordValue")
        if not (x.cs == src):
            raise ValueError(f"the value is in {x.cs!r}, not in the source {src!r}")
        tr.q_to_c(x._q, p, "q")
        if x.is_vector:
            tf_apply_vector(p, m, p)
        else:
            tf_apply_point(p, m, p)
        return CoordValue._make(dst, tr.q_from_c(p), x.is_vector)
    if isinstance(x, CoordCloud):
        if vector:
            raise TypeError("vector= applies to raw arrays; a CoordCloud carries its own kind")
        if not (x.cs == src):
            raise ValueError(f"the cloud is in {x.cs!r}, not in the source {src!r}")
        return CoordCloud._make(dst, map_rows(m, src, dst, x._array, x._vector, out),
                                x._vector)
    if isinstance(x, (Coordsys, WCS_t)):
        raise TypeError("a transform maps quantities and values, not coordinate systems")
    # A 2-D array (or a sequence of sequences) is a cloud; anything else is
    # checked as one quantity (without converting it twice).
    if ((isinstance(x, np.ndarray) and (<object>x).ndim == 2)
            or (isinstance(x, (list, tuple)) and len(x) > 0
                and isinstance(x[0], (list, tuple, np.ndarray)))):
        return cloud_map(m, src._kind, cloud_input(x, tr.qdim, "x"), vector, out)
    if not isinstance(x, (np.ndarray, list, tuple)) and is_dask(x):
        return map_rows(m, src, dst, x, vector, out)
    if out is not None:
        raise TypeError("out= applies to (N, d) arrays and clouds, not to a single quantity")
    tr.q_to_c(x, p, "x")
    if vector:
        tf_apply_vector(p, m, p)
    else:
        tf_apply_point(p, m, p)
    return tr.q_from_c(p)
