# cython: language_level=3
"""Transforms between two coordinate systems: ``mapCS`` and ``CoordTf``."""

cimport cython
from libc.string cimport memcpy

import numpy as np

from ninpos._coordsys cimport (
    Coordsys,
    as_coordsys,
    coordsys_from_node,
    coordsys_map,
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
from ninpos._status cimport POS_OFFSET_DEFAULT_HOP_LIMIT, as_hop_limit
from ninpos.traits cimport Traits, traits_of_kind

from copy import deepcopy

from ninpos._coordsys import WCS
from ninpos._dask import is_dask, map_dask

__all__ = ["mapCS", "CoordTf", "Mapping"]

cdef object _matmul_error(object other):
    """What ``t @ x`` says when it is not ``CoordTf @ CoordTf``."""
    if isinstance(other, Mapping):
        return TypeError("only CoordTf snapshots compose: take bridge.snapshot() first")
    return TypeError("a mapping is not a matrix: use t(x) to map quantities, arrays, "
                     "values or clouds, or t.tf for the matrix (np.asarray(t) also gives it)")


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
    t.set_ends(src, dst)
    return t


cdef CoordTf coordtf_new(Coordsys src, Coordsys dst, const double* m):
    cdef CoordTf t = CoordTf.__new__(CoordTf)
    memcpy(t.m, m, 16 * sizeof(double))
    t.set_ends(src, dst)
    return t


@cython.freelist(8)
cdef class Mapping:
    """Base of ``CoordTf`` and ``Bridge``: a transform from ``src`` to ``dst``.

    Subclasses decide what "the transform" is through ``current()``: a
    snapshot returns it as computed, a bridge first brings it up to date.
    """

    def __cinit__(self):
        # ``__new__`` alone skips every constructor: that object is a valid
        # identity from the world to the world of Rigid3 (ends None, kind 0).
        tf_identity(self.m)

    cdef void set_ends(self, Coordsys src, Coordsys dst) noexcept:
        # Plain handles are made again at first use of ``src``/``dst``, which
        # most uses never ask for; a subclass handle is copied now, keeping
        # its type.
        self._src_node = src.node
        self._dst_node = dst.node
        self._kind = src._kind
        self._src = None if type(src) is Coordsys else src.linked_copy()
        self._dst = None if type(dst) is Coordsys else dst.linked_copy()

    cdef Coordsys src_handle(self):
        if self._src is None:
            self._src = coordsys_from_node(self._src_node, self._kind)
        return self._src

    cdef Coordsys dst_handle(self):
        if self._dst is None:
            self._dst = coordsys_from_node(self._dst_node, self._kind)
        return self._dst

    cdef const double* current(self) except NULL:
        return self.m

    # NumPy defers its operators to this class, so ``t @ ndarray`` and
    # ``ndarray @ t`` reach ``__matmul__``/``__rmatmul__`` below and raise a
    # message saying what to do; ``np.asarray(t)`` still gives the matrix.
    __array_ufunc__ = None

    def __matmul__(self, other):
        raise _matmul_error(other)

    def __rmatmul__(self, other):
        raise _matmul_error(other)

    @property
    def tf(self):
        """The transform, as the traits' ``tf_data_type`` (a new array)."""
        return traits_of_kind(self._kind).tf_from_c(self.current(), None)

    @property
    def src(self):
        """The source coordinate system (a linked copy)."""
        return self.src_handle()

    @property
    def dst(self):
        """The destination coordinate system (a linked copy)."""
        return self.dst_handle()

    @property
    def traits(self):
        return traits_of_kind(self._kind)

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
        cdef const double* m = self.current()
        cdef Traits tr = traits_of_kind(self._kind)
        # A 2-D array (or a sequence of sequences) is a cloud; anything else is
        # one quantity (checked without converting it twice).  Values and
        # clouds map themselves through ``t`` (see ninpos.values): the core
        # knows only the name of that method.
        if isinstance(x, np.ndarray):
            if (<object>x).ndim == 2:
                return cloud_map(m, self._kind, cloud_input(x, tr.qdim, "x"), vector, out)
        elif isinstance(x, (list, tuple)):
            if len(x) > 0 and isinstance(x[0], (list, tuple, np.ndarray)):
                return cloud_map(m, self._kind, cloud_input(x, tr.qdim, "x"), vector, out)
        elif is_dask(x):
            # Lazily, block by block, through a snapshot taken now.
            return map_dask(coordtf_new(self.src_handle(), self.dst_handle(), m), x,
                            vector, out)
        else:
            mapped_by = getattr(x, "_mapped_by", None)
            if mapped_by is not None:
                return mapped_by(self, vector, out)
            if isinstance(x, Coordsys):
                raise TypeError("a transform maps quantities and values, not coordinate "
                                "systems")
        if out is not None:
            raise TypeError("out= applies to (N, d) arrays and clouds, not to a single "
                            "quantity")
        cdef double p[3]
        tr.q_to_c(x, p, "x")
        if vector:
            tf_apply_vector(p, m, p)
        else:
            tf_apply_point(p, m, p)
        return tr.q_from_c(p)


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
        if tf_invert(m, self.m, self._kind) != POS_OK:
            raise ValueError("CoordTf.inverse: the transform is singular")
        return coordtf_new(self.dst_handle(), self.src_handle(), m)

    def __matmul__(self, other):
        """``t_bc @ t_ab`` is the transform from a to c."""
        if not isinstance(other, CoordTf):
            raise _matmul_error(other)
        cdef CoordTf ab = <CoordTf>other
        if ab._dst_node is not self._src_node:
            raise ValueError(f"cannot compose: the right operand maps to {ab.dst_handle()!r}, "
                             f"the left one maps from {self.src_handle()!r}")
        if ab._kind != self._kind:
            raise TypeError("cannot compose transforms of different traits")
        cdef double m[16]
        tf_compose(m, self.m, ab.m)
        return coordtf_new(ab.src_handle(), self.dst_handle(), m)

    def __rmatmul__(self, other):
        raise _matmul_error(other)

    def __reduce__(self):
        # The matrix and two small stand-ins for the ends, never their trees:
        # see _restore_coordtf.
        return (_restore_coordtf, (self._kind, self.tf, _standin(self.src_handle()),
                                   _standin(self.dst_handle())))

    def __copy__(self):
        return self    # immutable

    def __deepcopy__(self, memo):
        # The ends' trees are cloned (memo-aware), as Coordsys deep copies are.
        return coordtf_new(deepcopy(self.src_handle(), memo),
                           deepcopy(self.dst_handle(), memo), self.m)

    def __repr__(self):
        return f"<CoordTf {self.src_handle()!r} -> {self.dst_handle()!r}>"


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
