"""Values in a coordinate system: points and free vectors (``CoordValue``),
and clouds of them (``CoordCloud``).

A value holds a linked copy of its coordinate system, so it moves with it:
its raw quantity ``q`` stays the same while its world position follows the
coordinate system.  Arithmetic is frame-safe: operands in other coordinate
systems are mapped into the left operand's first.
"""

from numbers import Real

import numpy as np

from ninpos._cloud import check_cloud_array
from ninpos._coordsys import Coordsys, _register_value_classes
from ninpos._dask import check_rows, is_dask
from ninpos._status import _check_stamp
from ninpos._transform import mapCS
from ninpos.traits import check_same_traits

__all__ = ["CoordCloud", "CoordValue"]


def _as_cs(cs, what="cs"):
    if isinstance(cs, Coordsys):
        return cs
    raise TypeError(f"{what} must be a Coordsys or WCS, got {type(cs).__name__}")


class _InCs:
    """What values and clouds share: a linked copy of their coordinate system
    (so they move with it), whether they are free vectors, and no NumPy
    arithmetic (``x + ndarray`` raises instead of mixing raw numbers of an
    unknown frame into frame-safe data; ``np.asarray(x)`` still works), and
    the time they were measured at (``stamp``, None: the present)."""

    __slots__ = ("_cs", "_vector", "_stamp")
    __array_ufunc__ = None

    @property
    def stamp(self):
        """The time (float seconds) this was measured at; None: the present."""
        return self._stamp

    def _map_to(self, other):
        # ``to(other)`` at this value's stamp (the present when None).
        return mapCS(self._cs, other, stamp=self._stamp)

    def _mapped_stamp(self, t):
        # The stamp of ``t(self)``: a stamped value maps only through a
        # transform of its own time, or through a present-time one (a Bridge,
        # a CoordTf of stamp None) on a static path, valid at every time.
        ts = getattr(t, "src_stamp", None)
        if self._stamp is not None and ts is not None and ts != self._stamp:
            raise ValueError(f"the {self._noun} is stamped {self._stamp!r}, the transform "
                             f"is of stamp {ts!r}")
        out = getattr(t, "stamp", None)
        if out is None and self._stamp is not None:
            held = t._history_on_path()
            if held is not None:
                noun = self._noun
                raise ValueError(
                    f"the {noun} is stamped {self._stamp!r} but this mapping is of the "
                    f"present, and frame {held} on its path holds samples: the present is "
                    f"not the {noun}'s time; map it with {noun}.to(dst) or "
                    f"mapCS(src, dst, stamp={noun}.stamp)")
        return self._stamp if out is None else out

    @property
    def cs(self):
        """The coordinate system (a linked copy, equal to the one given)."""
        return self._cs

    @property
    def is_vector(self):
        """True for free vectors, False for points."""
        return self._vector

    @property
    def traits(self):
        return self._cs.traits

    _noun = "value"

    def _check_mapped_by(self, t, vector):
        # A mapping ``t`` maps a value or a cloud only from its source.
        if vector:
            raise TypeError(f"vector= applies to raw data; a {type(self).__name__} carries "
                            f"its own kind")
        if not (self._cs == t.src):
            raise ValueError(f"the {self._noun} is in {self._cs!r}, not in the source "
                             f"{t.src!r}")


class CoordValue(_InCs):
    """A point or, with ``vector=True``, a free vector in a coordinate system.

    Parameters
    ----------
    cs : Coordsys or WCS
        The coordinate system the quantity is expressed in.
    q : array_like, optional
        The raw quantity (the traits' ``quantity_shape``); default zero.
        NaN is allowed (it propagates).
    vector : bool, optional
        A free vector: mapped by rotation (the linear part) only.
    stamp : float, optional
        The time it was measured at (finite float seconds); None: the
        present.  ``to(other)`` maps it at that time and keeps the stamp.
        A present-time mapping (a ``Bridge``, a ``mapCS`` without
        ``stamp``) maps it only when no frame on its path holds samples (a
        static path is the same at every time: the stamp is kept); otherwise
        it raises ``ValueError`` naming ``value.to(dst)`` and
        ``mapCS(src, dst, stamp=value.stamp)``.

    Notes
    -----
    ``p1 - p2`` is a vector in ``p1.cs`` (``p2`` mapped there first, at
    the operands' stamp; operands stamped at different times raise
    ``ValueError``);
    ``p + v``, ``v + p``, ``v + w``, ``p - v``, ``-v``, ``v * s``, ``s * v``
    and ``v / s`` likewise.  ``p1 + p2`` (adding points), ``-p`` and ``p * s``
    raise ``TypeError``, as does mixing traits.

    Examples
    --------
    >>> from ninpos import Coordsys, WCS, transforms
    >>> cam = Coordsys(WCS, transforms.translation([0.0, 0.0, 1.0]))
    >>> p = cam.point([1.0, 0.0, 0.0])
    >>> p.q_in(WCS)
    array([1., 0., 1.])
    >>> (p - cam.origin()).q
    array([1., 0., 0.])
    """

    __slots__ = ("_q",)

    def __init__(self, cs, q=None, *, vector=False, stamp=None):
        cs = _as_cs(cs)
        traits = cs.traits
        self._stamp = _check_stamp(stamp)
        self._q = traits.zero() if q is None else traits.validate_quantity(q)
        self._cs = cs.linked_copy()
        self._vector = bool(vector)

    @classmethod
    def _make(cls, cs, q, vector, stamp=None):
        # Internal: ``q`` already a checked float64 array owned by the value.
        v = cls.__new__(cls)
        v._cs = cs.linked_copy()
        v._q = q
        v._vector = vector
        v._stamp = stamp
        return v

    @property
    def q(self):
        """A copy of the raw quantity (float64)."""
        return self._q.copy()

    def _mapped_by(self, t, vector, out):
        # ``t(value)``: a mapping hands the value to this method.
        self._check_mapped_by(t, vector)
        if out is not None:
            raise TypeError("out= applies to arrays and clouds, not to a CoordValue")
        stamp = self._mapped_stamp(t)
        return CoordValue._make(t.dst, t(self._q, vector=self._vector), self._vector, stamp)

    def to(self, other):
        """The same value as a ``CoordValue`` in ``other``.

        Mapped at its stamp, which it keeps.

        Parameters
        ----------
        other : Coordsys or WCS
            The coordinate system to express the value in.

        Returns
        -------
        CoordValue
            The value in ``other``.

        Raises
        ------
        TypeError
            ``other`` has other traits or is not a coordinate system.
        ExtrapolationError
            A frame on the path holds no data at the value's stamp.
        """
        return self._map_to(other)(self)

    def q_in(self, other):
        """The raw quantity expressed in ``other``: ``self.to(other).q``.

        Parameters
        ----------
        other : Coordsys or WCS
            The coordinate system to express the value in.

        Returns
        -------
        ndarray
            The quantity, of the traits' ``quantity_shape``.
        """
        return self.to(other)._q

    # -- frame-safe algebra ------------------------------------------------------------

    def _in_my_cs(self, other):
        # ``other``'s quantity in this value's frame, and the stamp they share.
        check_same_traits(self._cs.traits.kind, other._cs.traits.kind, "cannot combine values")
        if self._stamp is not None and other._stamp is not None \
                and self._stamp != other._stamp:
            raise ValueError(f"cannot combine values stamped {self._stamp!r} and "
                             f"{other._stamp!r}")
        stamp = self._stamp if self._stamp is not None else other._stamp
        t = mapCS(other._cs, self._cs, stamp=stamp)
        return t(other._q, vector=other._vector), stamp

    def __sub__(self, other):
        if not isinstance(other, CoordValue):
            return NotImplemented
        if self._vector and not other._vector:
            raise TypeError("vector - point is not defined")
        q, stamp = self._in_my_cs(other)
        # point - point = vector; point - vector = point; vector - vector = vector
        return CoordValue._make(self._cs, self._q - q, self._vector or not other._vector,
                                stamp)

    def __add__(self, other):
        if not isinstance(other, CoordValue):
            return NotImplemented
        if not self._vector and not other._vector:
            raise TypeError("point + point is not defined (subtract points, or add a vector)")
        q, stamp = self._in_my_cs(other)
        return CoordValue._make(self._cs, self._q + q, self._vector and other._vector, stamp)

    def __neg__(self):
        if not self._vector:
            raise TypeError("-point is not defined (negate a vector)")
        return CoordValue._make(self._cs, -self._q, True, self._stamp)

    def _scalar(self, s, op):
        if not self._vector:
            raise TypeError(f"point {op} scalar is not defined (scale a vector)")
        if isinstance(s, bool) or not isinstance(s, Real):
            return None
        return float(s)

    def __mul__(self, s):
        f = self._scalar(s, "*")
        if f is None:
            return NotImplemented
        return CoordValue._make(self._cs, self._q * f, True, self._stamp)

    __rmul__ = __mul__

    def __truediv__(self, s):
        f = self._scalar(s, "/")
        if f is None:
            return NotImplemented
        return CoordValue._make(self._cs, self._q / f, True, self._stamp)

    def __eq__(self, other):
        if not isinstance(other, CoordValue):
            return NotImplemented
        return (self._cs == other._cs and self._vector == other._vector
                and self._stamp == other._stamp
                and np.array_equal(self._q, other._q, equal_nan=True))

    __hash__ = None

    def __array__(self, dtype=None, copy=None):
        return self._q.copy() if dtype is None else self._q.astype(dtype)

    def __reduce__(self):
        return (CoordValue._make, (self._cs, self._q, self._vector, self._stamp))

    def __repr__(self):
        kind = "vector" if self._vector else "point"
        at = "" if self._stamp is None else f" at {self._stamp!r}"
        return (f"CoordValue({kind} {np.array2string(self._q, separator=', ')} "
                f"in {self._cs!r}{at})")


class CoordCloud(_InCs):
    """N points (or, with ``vector=True``, N free vectors) in one coordinate system.

    Parameters
    ----------
    cs : Coordsys or WCS
        The coordinate system the quantities are expressed in; the cloud holds
        a linked copy, so it moves with ``cs``.
    array : array_like, shape (N, d)
        ``d`` is the traits' quantity size (3, or 2 for Rigid2).  A float32 or
        float64 array in native byte order is kept as it is, *without a copy*,
        in any memory layout (C or Fortran order, sliced, negative strides):
        writing into it changes the cloud.  Integer arrays and nested
        sequences are converted to a new float64 array.  Other dtypes
        (float16, long double, complex, bool, object, non-native byte order)
        raise ``TypeError``; a wrong shape raises ``ValueError``.  NaN is
        allowed (it is mapped like any number).  A ``dask.array.Array``
        chunked by rows only is kept as it is, lazily (see ``ninpos._dask``).
    vector : bool, optional
        Free vectors: mapped by the linear part only, never translated.
    stamp : float, optional
        The time it was measured at; None: the present.  ``to(other)`` maps
        it at that time and keeps the stamp.  As for a ``CoordValue``, a
        present-time mapping maps a stamped cloud only on a path where no
        frame holds samples (``ValueError`` otherwise, nothing written into
        ``out``).

    Notes
    -----
    ``c.to(other)`` and ``c.array_in(other)`` map every quantity in C without
    the GIL and keep the dtype: a float32 cloud maps to float32 (computed in
    float32, with the transform rounded to float32 once).  Arithmetic with
    NumPy arrays raises ``TypeError``, as for values: ``np.asarray(c)`` or
    ``c.array`` give the raw numbers.  ``c[i]`` is a ``CoordValue`` (float64 quantity),
    ``c[a:b]`` a cloud viewing the same memory.

    Examples
    --------
    >>> import numpy as np
    >>> from ninpos import Coordsys, WCS, transforms
    >>> lidar = Coordsys(WCS, transforms.translation([0.0, 0.0, 2.0]))
    >>> c = lidar.cloud(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    >>> c.array_in(WCS)
    array([[1., 0., 2.],
           [0., 1., 2.]])
    >>> len(c), c[1].q
    (2, array([0., 1., 0.]))
    """

    __slots__ = ("_array",)
    _noun = "cloud"

    def __init__(self, cs, array, *, vector=False, stamp=None):
        cs = _as_cs(cs)
        self._stamp = _check_stamp(stamp)
        d = cs.traits.quantity_shape[0]
        self._array = (check_rows(array, d, "array") if is_dask(array)
                       else check_cloud_array(array, d, "array"))
        self._cs = cs.linked_copy()
        self._vector = bool(vector)

    @classmethod
    def _make(cls, cs, array, vector, stamp=None):
        # Internal: ``array`` already a checked (N, d) float32/float64 array.
        c = cls.__new__(cls)
        c._cs = cs.linked_copy()
        c._array = array
        c._vector = vector
        c._stamp = stamp
        return c

    @property
    def array(self):
        """The raw ``(N, d)`` array (the array held, not a copy)."""
        return self._array

    @property
    def dtype(self):
        """The dtype of the quantities: float32 or float64."""
        return self._array.dtype

    def __len__(self):
        return self._array.shape[0]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return CoordCloud._make(self._cs, self._array[index], self._vector, self._stamp)
        if isinstance(index, bool) or not hasattr(index, "__index__"):
            raise TypeError(f"cloud indices must be integers or slices, got "
                            f"{type(index).__name__}")
        q = np.array(self._array[index], dtype=np.float64)   # IndexError when out of range
        return CoordValue._make(self._cs, q, self._vector, self._stamp)

    def _mapped_by(self, t, vector, out):
        # ``t(cloud)``: a mapping hands the cloud to this method.
        self._check_mapped_by(t, vector)
        stamp = self._mapped_stamp(t)
        return CoordCloud._make(t.dst, t(self._array, vector=self._vector, out=out),
                                self._vector, stamp)

    def to(self, other, *, out=None):
        """The same quantities as a ``CoordCloud`` in ``other`` (``WCS`` allowed).

        A cloud holding a dask array maps lazily: the result holds a dask
        array of the same chunks and dtype (``out=`` raises ``ValueError``);
        see ``ninpos._dask``.

        Parameters
        ----------
        other : Coordsys or WCS
            The coordinate system to express the cloud in.
        out : ndarray, optional
            Writeable ``(N, d)`` array of this cloud's dtype to fill (any
            strides; it may be ``self.array`` itself, for an in-place map).
            A map interrupted by Ctrl-C (``KeyboardInterrupt``, checked
            every ``2**20`` points) leaves it partly written.

        Returns
        -------
        CoordCloud
            The cloud in ``other``, its array ``out`` when given.

        Raises
        ------
        TypeError
            ``other`` has other traits, or ``out`` is not an ndarray.
        ValueError
            ``out`` of another shape or dtype, read-only, or partly
            overlapping the cloud.
        """
        return self._map_to(other)(self, out=out)

    def array_in(self, other, *, out=None):
        """The raw ``(N, d)`` array expressed in ``other`` (same dtype).

        Parameters
        ----------
        other : Coordsys or WCS
            The coordinate system to express the cloud in.
        out : ndarray, optional
            As for ``to``.

        Returns
        -------
        ndarray
            ``self.to(other, out=out).array``.
        """
        return self._map_to(other)(self, out=out)._array

    def __array__(self, dtype=None, copy=None):
        a = np.asarray(self._array)    # a dask array is computed here
        if dtype is not None and np.dtype(dtype) != a.dtype:
            return a.astype(dtype)
        return a.copy() if copy else a

    def __reduce__(self):
        # The handle pickles its node chain through the pickle memo: a cloud
        # pickled with its coordinate system comes back linked to it.
        return (CoordCloud._make, (self._cs, self._array, self._vector, self._stamp))

    def __repr__(self):
        kind = "vectors" if self._vector else "points"
        return (f"CoordCloud({len(self)} {kind} {self._array.dtype} "
                f"in {self._cs!r})")

    def __str__(self):
        # The frame, the count and the dtype, then the rows as NumPy prints
        # them (long clouds summarised with "...", as print(array) does).
        kind = "vectors" if self._vector else "points"
        return (f"CoordCloud of {len(self)} {kind}, {self._array.dtype}, in {self._cs!r}:\n"
                f"{np.array2string(self._array)}")


_register_value_classes(CoordValue, CoordCloud)
