# cython: language_level=3
"""The public C-level API of ninpos: module-level ``cdef`` functions over an
opaque node pointer, for other Cython extensions (declared in ``capi.pxd``).

Use::

    from ninpos cimport capi

    cdef capi.pos_node_t* n = capi.pos_coordsys_node(cs)   # with the GIL
    cdef double m[16]
    with nogil:
        rc = capi.pos_walk(n, capi.pos_default_hop_limit(), m)

and build with ``cythonize(..., include_path=[ninpos.get_include()])``.

Error convention
----------------
* The ``noexcept nogil`` functions never touch Python objects nor raise: they
  return a status code, ``POS_OK`` (0) on success, else one of the
  ``POS_ERR_*`` codes; their output arguments are unchanged after an error.
  ``pos_raise_status(status, hop_limit, what)`` turns any code into the
  exception the Python API raises (``HopLimitExceededError``, ``ValueError``,
  ``TypeError`` for ``POS_ERR_KIND``, ``MemoryError``).
* The ``*_checked`` functions (``except -1 nogil``) raise that exception
  instead (they take the GIL only to raise).
* ``pos_map_at`` (the stamped walk) returns ``POS_ERR_EXTRAPOLATION`` for a
  stamp outside a node's samples, and ``pos_tf_series`` too (nothing
  written).
* ``pos_coordsys_node`` and ``pos_coordsys_kind`` need the GIL: they raise
  ``TypeError`` for an object that is not a ``Coordsys`` or ``WCS``.
  ``pos_coordsys_node`` returns NULL without an error for a WCS handle (the
  world has no node), hence ``except? NULL``: a caller tells the two apart
  with ``PyErr_Occurred`` (Cython does it).
* A NULL node is the world wherever a walk takes one (``pos_walk``,
  ``pos_map``); the state accessors return ``POS_ERR_ARG`` (or 0 / -1) for it.

Threading contract
------------------
* The walks (``pos_walk``, ``pos_map``, ``pos_depth``) and the kernels run
  without the GIL and may run concurrently from any number of threads on the
  same tree, as long as no thread mutates that tree meanwhile: no move
  (``tf`` set, ``pos_set_local``), re-parenting, lock or unlock of a node on
  a walked path, and no dropping of the last handle on a walked node.  Those
  are data races (torn transforms, or a freed node) that ninpos cannot detect
  without the GIL; the caller serialises them (e.g. mutate only between
  parallel sections).
* A node pointer is valid only while the caller holds a Python reference to
  a ``Coordsys`` on that node or on one of its descendants (a node keeps its
  parents alive).  Keep the ``Coordsys`` objects in a list for the duration
  of a ``nogil`` section.
* The mutators (``pos_set_local``, ``pos_lock``, ``pos_unlock``) may be called
  without the GIL; they take it briefly so that the global version counter
  stays ordered with the mutations made from Python.
* ``pos_map_at`` reads the nodes' samples in place, without the GIL: no
  thread may record, clear or prune samples on a node of the path meanwhile
  (``set_tf``, ``cache_time``, ``clear_history``, ``set_q(stamp=)``).
  ``pos_tf_series`` follows the rule of ``ninpos.tf_series``: it copies what
  it reads under the GIL first, then walks without it, so Python threads
  recording samples meanwhile are safe.
"""

from ninpos cimport _kernels as K
from ninpos cimport _node as N
cimport numpy as cnp
from cpython.mem cimport PyMem_RawFree, PyMem_RawMalloc
from cpython.ref cimport PyObject
from libc.math cimport isfinite
from libc.string cimport memcpy
from ninpos._cloud cimport cloud_map_contig3
from ninpos._coordsys cimport Coordsys
from ninpos._registry cimport JAC_ALIGNED, JAC_LOCAL, JAC_WORLD, Registry
from ninpos._status cimport POS_OFFSET_DEFAULT_HOP_LIMIT, raise_status
from ninpos._transform cimport pos_series, series_free, series_plan, series_run


cnp.import_array()

__all__ = []


# The interface redeclares the kernels' codes (it may not cimport): refuse to
# load if they ever drift apart.
if (K.POS_OK, K.POS_ERR_HOP_LIMIT, K.POS_ERR_SINGULAR, K.POS_ERR_NONFINITE,
        K.POS_ERR_LAST_ROW, K.POS_ERR_NOT_ORTHONORMAL, K.POS_ERR_REFLECTION,
        K.POS_ERR_NOT_PLANAR, K.POS_ERR_NOMEM, K.POS_ERR_KIND, K.POS_ERR_ARG,
        K.POS_ERR_EXTRAPOLATION,
        K.POS_RIGID3, K.POS_AFFINE3, K.POS_OFFSET3, K.POS_RIGID2) != (
        POS_OK, POS_ERR_HOP_LIMIT, POS_ERR_SINGULAR, POS_ERR_NONFINITE,
        POS_ERR_LAST_ROW, POS_ERR_NOT_ORTHONORMAL, POS_ERR_REFLECTION,
        POS_ERR_NOT_PLANAR, POS_ERR_NOMEM, POS_ERR_KIND, POS_ERR_ARG,
        POS_ERR_EXTRAPOLATION,
        POS_RIGID3, POS_AFFINE3, POS_OFFSET3, POS_RIGID2):
    raise ImportError("ninpos.capi: status codes or kinds differ from ninpos._kernels")
if (JAC_WORLD, JAC_LOCAL, JAC_ALIGNED) != (
        POS_JACOBIAN_WORLD, POS_JACOBIAN_LOCAL, POS_JACOBIAN_ALIGNED):
    raise ImportError("ninpos.capi: Jacobian frames differ from ninpos._registry")


cdef inline N.pos_node* _real(const pos_node_t* n) noexcept nogil:
    # pos_node_t is the opaque name of _node's pos_node.
    return <N.pos_node*>n


cdef inline bint _bad_kind(int kind) noexcept nogil:
    return kind < POS_RIGID3 or kind > POS_RIGID2


# -- handles ----------------------------------------------------------------------------

cdef pos_node_t* pos_coordsys_node(object cs) except? NULL:
    if isinstance(cs, Coordsys):
        if (<Coordsys>cs).node is None:
            return NULL
        return <pos_node_t*>&(<Coordsys>cs).node.c
    raise TypeError(f"expected a ninpos Coordsys or WCS, got {type(cs).__name__}")


cdef int pos_coordsys_kind(object cs) except -1:
    if isinstance(cs, Coordsys):
        return (<Coordsys>cs)._kind
    raise TypeError(f"expected a ninpos Coordsys or WCS, got {type(cs).__name__}")


cdef int pos_raise_status(int status, long hop_limit, const char* what) except -1 nogil:
    if status == POS_OK:
        return 0
    with gil:
        raise_status(status, hop_limit,
                     what.decode("utf-8", "replace") if what != NULL else "ninpos.capi")
    return -1


# -- walks ------------------------------------------------------------------------------

cdef long pos_default_hop_limit() noexcept nogil:
    return POS_OFFSET_DEFAULT_HOP_LIMIT


cdef int pos_walk(const pos_node_t* n, long hop_limit, double* out16) noexcept nogil:
    if hop_limit < 0 or out16 == NULL:
        return POS_ERR_ARG
    return N.node_walk(_real(n), hop_limit, out16)


cdef int pos_map(pos_node_t* src, pos_node_t* dst, long hop_limit,
                 double* out16) noexcept nogil:
    if hop_limit < 0 or out16 == NULL:
        return POS_ERR_ARG
    cdef int kind = POS_RIGID3
    if src != NULL:
        kind = _real(src).kind
        if dst != NULL and _real(dst).kind != kind:
            return POS_ERR_KIND
    elif dst != NULL:
        kind = _real(dst).kind
    return N.node_map(_real(src), _real(dst), kind, hop_limit, out16)


cdef int pos_walk_checked(const pos_node_t* n, long hop_limit, double* out16) except -1 nogil:
    cdef int rc = pos_walk(n, hop_limit, out16)
    if rc != POS_OK:
        return pos_raise_status(rc, hop_limit, "tf_to_WCS")
    return 0


cdef int pos_map_checked(pos_node_t* src, pos_node_t* dst, long hop_limit,
                         double* out16) except -1 nogil:
    cdef int rc = pos_map(src, dst, hop_limit, out16)
    if rc != POS_OK:
        return pos_raise_status(rc, hop_limit, "mapCS")
    return 0


# -- kernels ----------------------------------------------------------------------------

cdef void pos_compose(double* out16, const double* a16, const double* b16) noexcept nogil:
    K.tf_compose(out16, a16, b16)


cdef int pos_invert(double* out16, const double* m16, int kind) noexcept nogil:
    if _bad_kind(kind):
        return POS_ERR_KIND
    return K.tf_invert(out16, m16, kind)


cdef int pos_check(const double* m16, int kind) noexcept nogil:
    if _bad_kind(kind):
        return POS_ERR_KIND
    return K.tf_check(m16, kind)


cdef int pos_map_points_d(const double* inp, double* out, Py_ssize_t n,
                          const double* m16, int vector) noexcept nogil:
    if n < 0:
        return POS_ERR_ARG
    cloud_map_contig3(inp, out, n, m16, vector)
    return POS_OK


cdef int pos_map_points_f(const float* inp, float* out, Py_ssize_t n,
                          const double* m16, int vector) noexcept nogil:
    # Computed in float32, with the transform rounded to float32 once, as for
    # a float32 CoordCloud: the same bits as the Python API.
    if n < 0:
        return POS_ERR_ARG
    cloud_map_contig3(inp, out, n, m16, vector)
    return POS_OK


# -- node state -------------------------------------------------------------------------

cdef int pos_get_local(const pos_node_t* n, double* out16) noexcept nogil:
    if n == NULL or out16 == NULL:
        return POS_ERR_ARG
    K.tf_copy(out16, _real(n).local)
    return POS_OK


cdef int pos_set_local(pos_node_t* n, const double* m16) noexcept nogil:
    if n == NULL or m16 == NULL:
        return POS_ERR_ARG
    cdef N.pos_node* c = _real(n)
    cdef double m[16]
    K.tf_copy(m, m16)       # check and store the same snapshot of the caller's data
    cdef int rc = K.tf_check(m, c.kind)
    if rc != POS_OK:
        return rc
    with gil:
        K.tf_copy(c.local, m)
        N.node_touch(c)
    return POS_OK


cdef int pos_lock(pos_node_t* n, long hop_limit) noexcept nogil:
    if n == NULL or hop_limit < 0:
        return POS_ERR_ARG
    with gil:
        return N.node_lock(_real(n), hop_limit)


cdef int pos_unlock(pos_node_t* n) noexcept nogil:
    if n == NULL:
        return POS_ERR_ARG
    with gil:
        N.node_unlock(_real(n))
    return POS_OK


cdef int pos_is_locked(const pos_node_t* n) noexcept nogil:
    return n != NULL and _real(n).locked != 0


cdef unsigned long long pos_version(const pos_node_t* n) noexcept nogil:
    return _real(n).version if n != NULL else 0


cdef unsigned long long pos_epoch() noexcept nogil:
    return N.pos_epoch()


cdef Py_ssize_t pos_depth(pos_node_t* n) noexcept nogil:
    return N.node_depth(_real(n)) if n != NULL else 0


cdef int pos_kind(const pos_node_t* n) noexcept nogil:
    return _real(n).kind if n != NULL else -1


cdef pos_node_t* pos_parent(const pos_node_t* n) noexcept nogil:
    return <pos_node_t*>_real(n).parent if n != NULL else NULL


# -- registries and robot models --------------------------------------------------------

cdef inline Registry _frames(pos_frames_t* fr):
    return <Registry><PyObject*>fr


cdef pos_frames_t* pos_frames_handle(object frames) except NULL:
    if not isinstance(frames, Registry):
        raise TypeError(f"expected a ninpos Frames or Model, got {type(frames).__name__}")
    return <pos_frames_t*><PyObject*>frames


cdef Py_ssize_t pos_frames_count(pos_frames_t* fr) noexcept nogil:
    if fr == NULL:
        return -1
    with gil:
        return _frames(fr).nlive


cdef Py_ssize_t pos_model_nq(pos_frames_t* fr) noexcept nogil:
    if fr == NULL:
        return -1
    with gil:
        return _frames(fr).nq if _frames(fr).q != NULL else -1


cdef int pos_frames_poses(pos_frames_t* fr, double* out, Py_ssize_t n) noexcept nogil:
    if fr == NULL or out == NULL:
        return POS_ERR_ARG
    with gil:
        try:
            _frames(fr).poses_c(out, n)
        except MemoryError:
            return POS_ERR_NOMEM
        except Exception:       # a status, never an unraisable exception
            return POS_ERR_ARG
    return POS_OK


cdef int pos_model_set_q(pos_frames_t* fr, const double* q, Py_ssize_t nq) noexcept nogil:
    cdef Py_ssize_t i
    if fr == NULL or (q == NULL and nq > 0):
        return POS_ERR_ARG
    for i in range(nq):
        if not isfinite(q[i]):
            return POS_ERR_NONFINITE
    with gil:
        if _frames(fr).q == NULL or _frames(fr).nq != nq or nq < 0:
            return POS_ERR_ARG
        try:
            _frames(fr).set_q_c(q, nq)
        except MemoryError:
            return POS_ERR_NOMEM
        except Exception:       # a joint transform would not be finite
            return POS_ERR_NONFINITE
    return POS_OK


cdef int pos_model_jacobian(pos_frames_t* fr, Py_ssize_t k, const double* q, Py_ssize_t nq,
                            int frame, double* out) noexcept nogil:
    cdef Py_ssize_t i
    if fr == NULL or out == NULL or nq < 0:
        return POS_ERR_ARG
    if frame != POS_JACOBIAN_WORLD and frame != POS_JACOBIAN_LOCAL and \
            frame != POS_JACOBIAN_ALIGNED:
        return POS_ERR_ARG
    if q != NULL:
        for i in range(nq):
            if not isfinite(q[i]):
                return POS_ERR_NONFINITE
    with gil:
        if _frames(fr).q == NULL or _frames(fr).nq != nq:
            return POS_ERR_ARG
        try:
            _frames(fr).jacobian_c(None, k, q, 1, frame, out)
        except MemoryError:
            return POS_ERR_NOMEM
        except ValueError:      # a zero quaternion, a joint transform not finite
            return POS_ERR_NONFINITE
        except Exception:       # k out of range
            return POS_ERR_ARG
    return POS_OK


# -- stamped walks ----------------------------------------------------------------------

cdef inline int _ends_kind(const pos_node_t* src, const pos_node_t* dst) noexcept nogil:
    """The kind of a walk between ``src`` and ``dst`` (NULL: the world), or -1
    across traits."""
    if src != NULL:
        if dst != NULL and _real(dst).kind != _real(src).kind:
            return -1
        return _real(src).kind
    return _real(dst).kind if dst != NULL else POS_RIGID3


cdef int pos_map_at(pos_node_t* src, pos_node_t* dst, double t, long hop_limit,
                    double* out16) noexcept nogil:
    if hop_limit < 0 or out16 == NULL or not isfinite(t):
        return POS_ERR_ARG
    cdef int kind = _ends_kind(src, dst)
    if kind < 0:
        return POS_ERR_KIND
    cdef N.pos_hop buf[32]
    cdef N.pos_hop* hops = buf
    cdef Py_ssize_t na = 0, nb = 0, failed = 0
    cdef int rc = N.node_path(_real(src), _real(dst), hop_limit, buf, 32, &hops, &na, &nb)
    if rc == POS_OK:
        rc = N.node_map_at(hops, na, nb, t, kind, out16, &failed)   # out16 kept on error
    if hops != buf:
        PyMem_RawFree(hops)
    return rc


cdef int pos_map_at_checked(pos_node_t* src, pos_node_t* dst, double t, long hop_limit,
                            double* out16) except -1 nogil:
    cdef int rc = pos_map_at(src, dst, t, hop_limit, out16)
    if rc != POS_OK:
        return pos_raise_status(rc, hop_limit, "mapCS")
    return 0


cdef int _series(const pos_node_t* src, const pos_node_t* dst, int kind,
                 const double* stamps, Py_ssize_t T, double* out) noexcept:
    """pos_tf_series with the GIL held: the plan of ``ninpos.tf_series`` (its
    copies of the samples, under the GIL), then its run without the GIL, into
    ``out`` only when every stamp succeeded (a Rigid3 run cannot fail, so it
    writes ``out`` directly; others go through a scratch buffer)."""
    cdef pos_series plan
    cdef Py_ssize_t failed = 0
    cdef double stamp = 0.0
    cdef double* dest = out
    cdef int rc = series_plan(&plan, _real(src), _real(dst), kind, stamps, T,
                              POS_OFFSET_DEFAULT_HOP_LIMIT, &failed, &stamp)
    if rc == K.POS_OK and kind != K.POS_RIGID3 and T > 0:
        dest = <double*>PyMem_RawMalloc(T * 16 * sizeof(double))
        if dest == NULL:
            rc = K.POS_ERR_NOMEM
    if rc == K.POS_OK:
        with nogil:
            rc = series_run(&plan, stamps, T, dest, &failed)
        if rc == K.POS_OK and dest != out:
            memcpy(out, dest, T * 16 * sizeof(double))
    if dest != out:
        PyMem_RawFree(dest)
    series_free(&plan)
    return rc


cdef int pos_tf_series(pos_node_t* src, pos_node_t* dst, const double* stamps,
                       Py_ssize_t T, double* out) noexcept nogil:
    if T < 0 or (T > 0 and (stamps == NULL or out == NULL)):
        return POS_ERR_ARG
    cdef int kind = _ends_kind(src, dst)
    if kind < 0:
        return POS_ERR_KIND
    cdef Py_ssize_t k
    for k in range(T):
        if not isfinite(stamps[k]):
            return POS_ERR_ARG
    with gil:
        return _series(src, dst, kind, stamps, T, out)
