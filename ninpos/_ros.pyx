# cython: language_level=3
"""ROS messages: the one module of ninpos that reads and writes them.

* ``from_ros(msg)`` / ``to_ros(tf)``: ``geometry_msgs/Transform`` (or
  ``TransformStamped``) to and from a ``(4, 4)`` (re-exported by
  ``ninpos.transforms``);
* ``ros_stamp(sec, nanosec)``: a ROS time as float seconds (re-exported by
  ``ninpos.io``), and ``msg_stamp`` of a ``header.stamp``;
* ``frame_id(v, path)``: a frame id with its leading ``/`` stripped;
* ``tf_stamped(msg, static)``: what ``Frames.set_msg`` passes to ``set``;
* ``decode_tf_messages(raws, statics, ros1)``: serialised ``TFMessage``
  bytes, as a bag stores them, decoded in C (``ninpos/src/pos_rosmsg.h``)
  into arrays, bit for bit what the per-message path gives.

The conversions are written once, in C (``pos_ros_transform``,
``pos_ros_stamp``), and used by both the per-message path and the decoder.
No ROS package is imported: messages are read through attributes or keys
(rclpy, rospy and rosbags' messages, plain dicts).
"""

cimport numpy as cnp
from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_Check, PyBytes_FromStringAndSize
from cpython.dict cimport PyDict_GetItem
from cpython.float cimport PyFloat_AS_DOUBLE
from cpython.long cimport PyLong_AsLongLongAndOverflow
from cpython.mem cimport PyMem_Free, PyMem_Realloc
from cpython.object cimport PyObject
from cpython.unicode cimport PyUnicode_DecodeUTF8
from libc.math cimport NAN, isfinite
from libc.stdint cimport int64_t
from libc.string cimport memcmp

import operator
from collections.abc import Mapping
from numbers import Real

import numpy as np

cnp.import_array()

__all__ = ["RosMsgError", "decode_tf_messages", "frame_id", "from_ros", "msg_stamp",
           "ros_stamp", "tf_stamped", "to_ros"]


cdef extern from "ninpos/src/pos_rosmsg.h":
    enum:
        POS_ROS_TF_OK
        POS_ROS_TF_NOT_UNIT
        POS_ROSMSG_OK
        POS_ROSMSG_TRUNCATED
        POS_ROSMSG_ENCAPSULATION
        POS_ROSMSG_COUNT
        POS_ROSMSG_STRING

    ctypedef struct pos_tf_rec:
        int64_t sec
        int64_t nanosec
        Py_ssize_t parent
        Py_ssize_t parent_len
        Py_ssize_t child
        Py_ssize_t child_len
        double t[3]
        double q[4]

    ctypedef struct pos_rosmsg_reader:
        Py_ssize_t pos

    int pos_ros_transform(const double* t, const double* q, double* out16,
                          double* norm2) noexcept nogil
    double pos_ros_stamp(int64_t sec, int64_t nanosec) noexcept nogil
    int pos_rosmsg_begin(pos_rosmsg_reader* r, const unsigned char* b, Py_ssize_t n,
                         int ros1, Py_ssize_t* count) noexcept nogil
    int pos_rosmsg_next(pos_rosmsg_reader* r, pos_tf_rec* rec) noexcept nogil


cdef tuple _FIELDS = ("translation.x", "translation.y", "translation.z",
                      "rotation.x", "rotation.y", "rotation.z", "rotation.w")
cdef object _MISSING = object()


# -- fields of a message ------------------------------------------------------------------

cdef dict _IS_MAPPING = {dict: True}   # type -> isinstance(x, Mapping), cached


cdef bint _is_mapping(object obj) except -1:
    cdef PyObject* v = PyDict_GetItem(_IS_MAPPING, type(obj))
    if v != NULL:
        return <object>v is True
    r = isinstance(obj, Mapping)
    if len(_IS_MAPPING) < 256:
        _IS_MAPPING[type(obj)] = r
    return r


cdef enum:                      # how a message object is read
    _DICT = 0                  # a dict: its keys
    _MAPPING = 1               # another Mapping: its keys
    _ATTRS = 2                 # anything else: its attributes


cdef inline int _kind(object obj) except -1:
    if type(obj) is dict:
        return _DICT
    return _MAPPING if _is_mapping(obj) else _ATTRS


cdef inline object _try_k(object obj, str key, int kind):
    """``obj[key]`` or ``obj.key`` (by ``kind``); ``_MISSING`` when absent."""
    cdef PyObject* v
    if kind == _DICT:
        v = PyDict_GetItem(obj, key)
        return <object>v if v != NULL else _MISSING
    if kind == _MAPPING:
        return obj[key] if key in obj else _MISSING
    return getattr(obj, key, _MISSING)


cdef inline object _get_k(object obj, str key, str prefix, int kind):
    """``obj.key`` (read by ``kind``), or ``ValueError`` naming the field
    ``prefix + key``."""
    r = _try_k(obj, key, kind)
    if r is _MISSING:
        raise ValueError(f"the message has no field {prefix}{key}")
    return r


cdef double _number(object obj, int kind, str key, str prefix) except? -1.0:
    """The real number ``obj.key`` (read by ``kind``): a missing field, a
    bool, a non-real or a non-finite value raises ``ValueError`` naming it."""
    cdef double f
    v = _try_k(obj, key, kind)
    if type(v) is float:
        f = PyFloat_AS_DOUBLE(v)
    elif v is _MISSING:
        raise ValueError(f"the message has no field {prefix}{key}")
    elif isinstance(v, bool) or not isinstance(v, Real):
        raise ValueError(f"the message field {prefix}{key} must be a real number, got "
                         f"{type(v).__name__}")
    else:
        f = float(v)
    if not isfinite(f):
        raise ValueError(f"the message field {prefix}{key} is not finite ({float(f)})")
    return f


cdef int _raise_tf(int rc, str prefix, const double* t, const double* q,
                   double n2) except -1:
    """The ``ValueError`` of a ``pos_ros_transform`` status."""
    cdef double v
    if rc == POS_ROS_TF_NOT_UNIT:
        raise ValueError(f"the message field {prefix}rotation is not a unit quaternion "
                         f"(squared norm {n2:.6g})")
    v = t[rc - 1] if rc <= 3 else q[rc - 4]
    raise ValueError(f"the message field {prefix}{_FIELDS[rc - 1]} is not finite "
                     f"({float(v)})")


cdef cnp.ndarray _new_4x4():
    cdef cnp.npy_intp dims[2]
    dims[0] = 4
    dims[1] = 4
    return cnp.PyArray_EMPTY(2, dims, cnp.NPY_DOUBLE, 0)


cdef object _from_ros(object msg, int kind=-1):
    """``from_ros``; ``kind``: that of ``msg`` when the caller knows it."""
    cdef double t[3]
    cdef double q[4]
    cdef double n2 = 0.0
    cdef str prefix = ""
    cdef str tp = "translation.", rp = "rotation."
    if kind < 0:
        kind = _kind(msg)
    inner = _try_k(msg, "transform", kind)
    if inner is not _MISSING:
        msg = inner
        kind = _kind(msg)
        prefix = "transform."
        tp = "transform.translation."
        rp = "transform.rotation."
    tr = _get_k(msg, "translation", prefix, kind)
    cdef int tkind = _kind(tr)
    t[0] = _number(tr, tkind, "x", tp)
    t[1] = _number(tr, tkind, "y", tp)
    t[2] = _number(tr, tkind, "z", tp)
    rot = _get_k(msg, "rotation", prefix, kind)
    kind = _kind(rot)
    q[0] = _number(rot, kind, "x", rp)
    q[1] = _number(rot, kind, "y", rp)
    q[2] = _number(rot, kind, "z", rp)
    q[3] = _number(rot, kind, "w", rp)
    cdef cnp.ndarray out = _new_4x4()
    cdef int rc = pos_ros_transform(t, q, <double*>cnp.PyArray_DATA(out), &n2)
    if rc != POS_ROS_TF_OK:
        _raise_tf(rc, prefix, t, q, n2)
    return out


def from_ros(msg):
    """A ``geometry_msgs/Transform`` or ``TransformStamped`` as a ``(4, 4)``.

    Parameters
    ----------
    msg : object or mapping
        Read through attributes or keys: ``translation.{x,y,z}`` and
        ``rotation.{x,y,z,w}``, under ``transform`` when the message has one
        (the stamped message; its header is not read).  rclpy and rospy
        messages, rosbags' dataclasses and plain dicts all qualify.

    Returns
    -------
    ndarray, shape (4, 4)
        float64.  The quaternion is normalised, as tf2 does.

    Raises
    ------
    ValueError
        A field is missing, not a real number or not finite (the message names
        it, e.g. ``transform.rotation.w``), or the quaternion's squared norm is
        more than 0.01 from 1 (tf2 refuses those too).

    Examples
    --------
    >>> from ninpos import transforms
    >>> msg = {"translation": {"x": 1.0, "y": 2.0, "z": 3.0},
    ...        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    >>> transforms.from_ros(msg)[:3, 3]
    array([1., 2., 3.])
    """
    return _from_ros(msg)


def to_ros(tf, *, parent=None, child=None, stamp=None):
    """A rigid ``(4, 4)`` as a plain ``geometry_msgs/Transform``-shaped dict,
    or with ``parent``, ``child`` or ``stamp`` a ``TransformStamped``-shaped
    one.

    Parameters
    ----------
    tf : array_like, shape (4, 4), or a Rigid3 CoordTf or Bridge
        A rigid transform (a mapping gives its current matrix).
    parent, child : str, optional
        ``header.frame_id`` and ``child_frame_id`` (default ``""``).
    stamp : float, optional
        ``header.stamp`` in float seconds, as ``sec``/``nanosec``: the
        integers whose ``ros_stamp`` is nearest ``stamp`` (exact arithmetic,
        so ``ros_stamp`` of them gives ``stamp`` back for any stamp that
        ``ros_stamp`` made); default 0.

    Returns
    -------
    dict
        ``{"translation": {"x", "y", "z"}, "rotation": {"x", "y", "z", "w"}}``
        of Python floats; the quaternion is unit, with SciPy's sign choice
        (see ``as_quaternion``).  With a keyword: ``{"header": {"frame_id",
        "stamp": {"sec", "nanosec"}}, "child_frame_id", "transform"}``.
        ``from_ros`` and ``Frames.set_msg`` read both back.

    Raises
    ------
    ValueError
        A wrong shape, a matrix that is not a rigid transform, or a stamp
        that is not finite.
    TypeError
        A non-numeric ``tf``, a frame id that is not a str.

    Examples
    --------
    >>> from ninpos import transforms
    >>> transforms.to_ros(transforms.translation([1.0, 0.0, 0.0]))["translation"]
    {'x': 1.0, 'y': 0.0, 'z': 0.0}
    >>> msg = transforms.to_ros(transforms.translation([1.0, 0.0, 0.0]), parent="odom",
    ...                         child="base_link", stamp=12.5)
    >>> msg["header"]["stamp"], msg["child_frame_id"]
    ({'sec': 12, 'nanosec': 500000000}, 'base_link')
    """
    from ninpos import transforms as T
    from ninpos._interop import _rigid_stack   # the rigid-transform check of interop

    if np.ndim(tf) != 2:
        raise ValueError(f"to_ros takes one (4, 4) transform, got shape {np.shape(tf)}")
    m = _rigid_stack(tf, "tf")[0]
    q = T.as_quaternion(m)
    transform = {"translation": dict(zip("xyz", map(float, m[:3, 3]), strict=True)),
                 "rotation": dict(zip("xyzw", map(float, q), strict=True))}
    if parent is None and child is None and stamp is None:
        return transform
    for v, what in ((parent, "parent"), (child, "child")):
        if v is not None and not isinstance(v, str):
            raise TypeError(f"to_ros: {what} must be a str, got {type(v).__name__}")
    sec, nanosec = _sec_nanosec(0.0 if stamp is None else stamp)
    return {"header": {"frame_id": parent or "", "stamp": {"sec": sec, "nanosec": nanosec}},
            "child_frame_id": child or "", "transform": transform}


cdef tuple _sec_nanosec(object stamp):
    """The ``(sec, nanosec)`` nearest float seconds ``stamp``, exactly."""
    from fractions import Fraction

    cdef double t = stamp
    if not isfinite(t):
        raise ValueError(f"to_ros: stamp must be finite, got {stamp!r}")
    total = round(Fraction(t) * 1_000_000_000)
    return divmod(int(total), 1_000_000_000)


# -- stamps and frame ids -----------------------------------------------------------------

cdef object _integer(object v, str what):
    if isinstance(v, bool):
        raise TypeError(f"{what} must be an integer, got bool")
    try:
        return operator.index(v)
    except TypeError:
        raise TypeError(f"{what} must be an integer, got {type(v).__name__}") from None


def ros_stamp(sec, nanosec):
    """A ROS time ``(sec, nanosec)`` as float seconds: the one conversion
    rule of ninpos, used by ``read_tf_bag`` and ``Frames.set_msg``.

    It is ``float(sec * 1_000_000_000 + nanosec) / 1e9``, evaluated in that
    order: the exact integer of nanoseconds, converted to the nearest float,
    divided by the float ``1e9`` (what rclpy's ``Time.nanoseconds / 1e9``
    gives; rospy's ``sec + nsec / 1e9`` differs by one float step for about
    a quarter of epoch-time stamps).  A stamp converted with it hits samples
    read from a bag exactly.

    Parameters
    ----------
    sec : int
        Whole seconds.
    nanosec : int
        Nanoseconds, in ``[0, 1e9)``.

    Returns
    -------
    float
        The stamp in float seconds.

    Raises
    ------
    TypeError
        A value that is not an integer.
    ValueError
        ``nanosec`` outside ``[0, 1e9)``.

    Examples
    --------
    >>> from ninpos.io import ros_stamp
    >>> ros_stamp(12, 345_000_000)
    12.345
    """
    return _ros_stamp(sec, nanosec)


cdef object _ros_stamp(object sec, object nanosec):
    cdef long long s, ns
    cdef int o1 = 0, o2 = 0
    if type(sec) is int and type(nanosec) is int:     # the common case, in C
        s = PyLong_AsLongLongAndOverflow(sec, &o1)
        ns = PyLong_AsLongLongAndOverflow(nanosec, &o2)
        if o1 == 0 and o2 == 0 and -(1LL << 33) < s < (1LL << 33) and 0 <= ns < 1_000_000_000:
            return pos_ros_stamp(s, ns)
    si = _integer(sec, "sec")
    nsi = _integer(nanosec, "nanosec")
    if not 0 <= nsi < 1_000_000_000:
        raise ValueError(f"nanosec must be in [0, 1e9), got {nsi}")
    return float(si * 1_000_000_000 + nsi) / 1e9


def msg_stamp(stamp):
    """``ros_stamp`` of a ``header.stamp``: ``sec``/``nanosec`` (ROS 2, and
    rosbags' messages of either ROS) or ``secs``/``nsecs`` (rospy); a
    missing or non-integer field raises ``ValueError`` naming it."""
    return _msg_stamp(stamp)


cdef object _msg_stamp(object stamp):
    cdef int kind = _kind(stamp)
    sec = _try_k(stamp, "sec", kind)
    if sec is not _MISSING:
        ns = _get_k(stamp, "nanosec", "header.stamp.", kind)
    else:
        sec = _try_k(stamp, "secs", kind)
        if sec is _MISSING:
            _get_k(stamp, "sec", "header.stamp.", kind)      # raises, naming sec
        ns = _get_k(stamp, "nsecs", "header.stamp.", kind)
    try:
        return _ros_stamp(sec, ns)
    except TypeError as e:
        raise ValueError(f"the message field header.stamp: {e}") from None


def frame_id(v, str path):
    """The frame id ``v`` (a str) with one leading ``/`` stripped (ROS 1
    style); ``ValueError`` naming the field ``path`` for a non-str or an
    empty id."""
    return _frame_id(v, path)


cdef str _frame_id(object v, str path):
    if type(v) is not str and not isinstance(v, str):
        raise ValueError(f"the message field {path} must be a str, got {type(v).__name__}")
    cdef str name = <str>v
    if len(name) and name[0] == "/":
        name = name[1:]
    if not name:
        raise ValueError(f"the message field {path} is empty")
    return name


def tf_stamped(msg, bint static=False):
    """``(child, parent, tf, stamp)`` of a ``geometry_msgs/TransformStamped``:
    what ``Frames.set_msg`` passes to ``set``; ``stamp`` is None when
    ``static``.  Fields are read in the order header.frame_id,
    child_frame_id, transform, header.stamp; the first bad one raises
    ``ValueError`` naming it."""
    cdef int kind = _kind(msg)
    header = _get_k(msg, "header", "", kind)
    cdef int hkind = _kind(header)
    parent = _frame_id(_get_k(header, "frame_id", "header.", hkind), "header.frame_id")
    child = _frame_id(_get_k(msg, "child_frame_id", "", kind), "child_frame_id")
    tf = _from_ros(msg, kind)
    stamp = None if static else _msg_stamp(_get_k(header, "stamp", "header.", hkind))
    return child, parent, tf, stamp


# -- the decoder --------------------------------------------------------------------------

class RosMsgError(ValueError):
    """A serialised message that cannot be decoded (``malformed``), or holds
    a transform ``Frames.set_msg`` would refuse: ``index`` is the message's
    position in the list given, ``str(e)`` the reason."""

    def __init__(self, index, reason, malformed=False):
        super().__init__(reason)
        self.index = index
        self.malformed = malformed


cdef str _status_reason(int rc, const unsigned char* b, Py_ssize_t n):
    if rc == POS_ROSMSG_ENCAPSULATION:
        return (f"not plain CDR: encapsulation header {b[0]:02x} {b[1]:02x} "
                f"(00 00 or 00 01 expected)")
    if rc == POS_ROSMSG_COUNT:
        return "the transform count is more than the message's bytes can hold"
    if rc == POS_ROSMSG_STRING:
        return "a CDR string of length 0 (no terminator)"
    return f"truncated or malformed: a field runs past the end of its {n} bytes"


cdef class _Recs:
    """A growable C array of decoded records (freed with the object)."""
    cdef pos_tf_rec* p
    cdef Py_ssize_t n, cap

    def __cinit__(self):
        self.p = NULL
        self.n = self.cap = 0

    def __dealloc__(self):
        PyMem_Free(self.p)

    cdef int reserve(self, Py_ssize_t extra) except -1:
        cdef Py_ssize_t cap = self.cap
        cdef pos_tf_rec* p
        if self.n + extra <= cap:
            return 0
        while cap < self.n + extra:
            cap = 2 * cap if cap >= 64 else 64
        p = <pos_tf_rec*>PyMem_Realloc(self.p, cap * sizeof(pos_tf_rec))
        if p == NULL:
            raise MemoryError("decode_tf_messages")
        self.p = p
        self.cap = cap
        return 0


cdef Py_ssize_t _intern(dict ids, list names, list keys, const char* data, Py_ssize_t off,
                        Py_ssize_t n, Py_ssize_t guess, str field, Py_ssize_t k) except -1:
    """The position in ``names`` of the frame id ``data[off:off + n]``
    (a new entry when unseen); ``guess``, when >= 0, is tried first."""
    cdef bytes key
    if guess >= 0:
        key = <bytes>keys[guess]
        if len(key) == n and memcmp(PyBytes_AS_STRING(key), data + off, n) == 0:
            return guess
    key = PyBytes_FromStringAndSize(data + off, n)
    found = ids.get(key)
    if found is not None:
        return found
    try:
        name = PyUnicode_DecodeUTF8(data + off, n, "strict")
    except UnicodeDecodeError as e:
        raise RosMsgError(k, f"the message field {field} is not UTF-8 ({e})", True) from None
    cdef Py_ssize_t i = len(names)
    names.append(name)
    keys.append(key)
    ids[key] = i
    return i


def decode_tf_messages(list raws, statics, bint ros1):
    """Decode serialised ``tf2_msgs/TFMessage`` (ROS 1 ``tf/tfMessage``) bytes.

    Parameters
    ----------
    raws : list of bytes-like
        One message each, as a bag stores it (rosbags' ``rawdata``).
    statics : sequence of bool
        Per message: True for a static topic (its stamps are not read, as
        ``Frames.set_msg(static=True)`` does not read them).
    ros1 : bool
        ROS 1 serialisation, else ROS 2 CDR (either byte order).

    Returns
    -------
    msg, parent, child : ndarray of intp, shape (T,)
        Per transform, in message order: its message's index, and the
        positions in ``names`` of its ``header.frame_id`` and
        ``child_frame_id`` (a leading ``/`` stripped).
    stamps : ndarray of float64, shape (T,)
        ``ros_stamp`` of the header stamp (NaN for static messages).
    tfs : ndarray of float64, shape (T, 4, 4)
        ``from_ros`` of the transform, bit for bit.
    names : list of str
        The frame ids in order of first appearance, each transform's parent
        before its child.

    Raises
    ------
    RosMsgError
        A ``ValueError`` naming the first message (``index``) that is
        truncated or malformed; else the first whose transform
        ``Frames.set_msg`` would refuse (an empty frame id, a non-finite
        value, a non-unit quaternion, a nanosec outside ``[0, 1e9)``), with
        ``set_msg``'s words.
    """
    cdef Py_ssize_t nmsg = len(raws), k, j, count, base
    cdef list bufs = [None] * nmsg
    cdef _Recs recs = _Recs()
    cdef cnp.ndarray counts = np.empty(nmsg, dtype=np.intp)
    cdef Py_ssize_t* cnt = <Py_ssize_t*>cnp.PyArray_DATA(counts)
    cdef pos_rosmsg_reader r
    cdef const unsigned char* b
    cdef Py_ssize_t n
    cdef int rc
    # Pass 1: the structure of every message (a malformed one anywhere is
    # reported before any refused transform, as a bag that cannot be read).
    for k in range(nmsg):
        raw = raws[k]
        if not PyBytes_Check(raw):
            raw = bytes(raw)
        bufs[k] = raw
        b = <const unsigned char*>PyBytes_AS_STRING(raw)
        n = len(<bytes>raw)
        rc = pos_rosmsg_begin(&r, b, n, ros1, &count)
        if rc == POS_ROSMSG_OK:
            recs.reserve(count)
            for j in range(count):
                rc = pos_rosmsg_next(&r, recs.p + recs.n + j)
                if rc != POS_ROSMSG_OK:
                    break
        if rc != POS_ROSMSG_OK:
            raise RosMsgError(k, _status_reason(rc, b, n), True)
        cnt[k] = count
        recs.n += count
    # Pass 2: ids, checks and conversions, in order.
    cdef Py_ssize_t total = recs.n
    cdef cnp.ndarray msg = np.empty(total, dtype=np.intp)
    cdef cnp.ndarray parent = np.empty(total, dtype=np.intp)
    cdef cnp.ndarray child = np.empty(total, dtype=np.intp)
    cdef cnp.ndarray stamps = np.empty(total, dtype=np.float64)
    cdef cnp.ndarray tfs = np.empty((total, 4, 4), dtype=np.float64)
    cdef Py_ssize_t* pm = <Py_ssize_t*>cnp.PyArray_DATA(msg)
    cdef Py_ssize_t* pp = <Py_ssize_t*>cnp.PyArray_DATA(parent)
    cdef Py_ssize_t* pc = <Py_ssize_t*>cnp.PyArray_DATA(child)
    cdef double* ps = <double*>cnp.PyArray_DATA(stamps)
    cdef double* pt = <double*>cnp.PyArray_DATA(tfs)
    cdef dict ids = {}
    cdef list names = []
    cdef list keys = []
    cdef pos_tf_rec* rec
    cdef const char* data
    cdef Py_ssize_t i = 0, prev = 0, prev_n = 0
    cdef double n2 = 0.0
    cdef bint static
    for k in range(nmsg):
        data = PyBytes_AS_STRING(<bytes>bufs[k])
        static = statics[k]
        base = i
        for j in range(cnt[k]):
            rec = recs.p + i
            if rec.parent_len == 0:
                raise RosMsgError(k, "the message field header.frame_id is empty")
            if rec.child_len == 0:
                raise RosMsgError(k, "the message field child_frame_id is empty")
            rc = pos_ros_transform(rec.t, rec.q, pt + 16 * i, &n2)
            if rc != POS_ROS_TF_OK:
                try:
                    _raise_tf(rc, "transform.", rec.t, rec.q, n2)
                except ValueError as e:
                    raise RosMsgError(k, str(e)) from None
            if static:
                ps[i] = NAN
            elif 0 <= rec.nanosec < 1_000_000_000:
                ps[i] = pos_ros_stamp(rec.sec, rec.nanosec)
            else:
                raise RosMsgError(k, f"nanosec must be in [0, 1e9), got {rec.nanosec}")
            # the same slot of the previous message usually names the same frames
            pp[i] = _intern(ids, names, keys, data, rec.parent, rec.parent_len,
                            pp[prev + j] if j < prev_n else -1, "header.frame_id", k)
            pc[i] = _intern(ids, names, keys, data, rec.child, rec.child_len,
                            pc[prev + j] if j < prev_n else -1, "child_frame_id", k)
            pm[i] = k
            i += 1
        prev = base
        prev_n = cnt[k]
    return msg, parent, child, stamps, tfs, names
