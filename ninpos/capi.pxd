# cython: language_level=3
"""The public C-level API of ninpos, for other Cython extensions.

Use it with ``from ninpos cimport capi`` (or ``from ninpos.capi cimport ...``)
and build with ``include_path=[ninpos.get_include()]``; see
``docs/cython_api.md`` and the module docstring of ``ninpos/capi.pyx`` for the
error convention and the threading contract.

This file is an ABI: it has no ``cimport`` of its own, the node is opaque
(reached only through these functions, so its layout may change), and every
declaration states its exception spec.  Entries are only ever added; the test
``tests/test_capi_abi.py`` fails when one is removed or changed.
"""

cdef extern from *:
    """
    /* Opaque handle on a ninpos node (the backend of a Coordsys). */
    typedef struct ninpos_pos_node ninpos_pos_node_t;
    """
    ctypedef struct pos_node_t "ninpos_pos_node_t":
        pass

cdef extern from *:
    """
    /* Opaque handle on a ninpos Frames or Model (a borrowed Python object). */
    typedef struct ninpos_pos_frames ninpos_pos_frames_t;
    """
    ctypedef struct pos_frames_t "ninpos_pos_frames_t":
        pass

# Status codes (C enum constants, same values as ninpos's kernels).  The C
# names carry a ``NINPOS_`` prefix so that they never clash with other headers.
cdef enum:
    POS_OK "NINPOS_POS_OK" = 0
    POS_ERR_HOP_LIMIT "NINPOS_POS_ERR_HOP_LIMIT" = 1        # walk needed more hops than allowed
    POS_ERR_SINGULAR "NINPOS_POS_ERR_SINGULAR" = 2          # affine transform not invertible
    POS_ERR_NONFINITE "NINPOS_POS_ERR_NONFINITE" = 3        # NaN or inf in a transform
    POS_ERR_LAST_ROW "NINPOS_POS_ERR_LAST_ROW" = 4          # last row is not exactly 0 0 0 1
    POS_ERR_NOT_ORTHONORMAL "NINPOS_POS_ERR_NOT_ORTHONORMAL" = 5
    POS_ERR_REFLECTION "NINPOS_POS_ERR_REFLECTION" = 6      # orthonormal but det -1
    POS_ERR_NOT_PLANAR "NINPOS_POS_ERR_NOT_PLANAR" = 7      # Rigid2 embedding violated
    POS_ERR_NOMEM "NINPOS_POS_ERR_NOMEM" = 8                # out of memory
    POS_ERR_EXTRAPOLATION "NINPOS_POS_ERR_EXTRAPOLATION" = 10  # a stamp outside a node's samples
    # Codes of the C API's own argument checks (>= 32, never used by kernels).
    POS_ERR_KIND "NINPOS_POS_ERR_KIND" = 32                 # traits mismatch or unknown kind
    POS_ERR_ARG "NINPOS_POS_ERR_ARG" = 33                   # NULL node/pointer, n < 0, limit < 0

# Kinds of transform (traits ids), as ``Traits.kind``.
cdef enum:
    POS_RIGID3 "NINPOS_POS_RIGID3" = 0
    POS_AFFINE3 "NINPOS_POS_AFFINE3" = 1
    POS_OFFSET3 "NINPOS_POS_OFFSET3" = 2
    POS_RIGID2 "NINPOS_POS_RIGID2" = 3

# Frames of a Jacobian (pos_model_jacobian), Pinocchio's reference frames.
cdef enum:
    POS_JACOBIAN_WORLD "NINPOS_POS_JACOBIAN_WORLD" = 0      # WORLD: spatial velocity
    POS_JACOBIAN_LOCAL "NINPOS_POS_JACOBIAN_LOCAL" = 1      # LOCAL: the frame's own axes
    POS_JACOBIAN_ALIGNED "NINPOS_POS_JACOBIAN_ALIGNED" = 2  # LOCAL_WORLD_ALIGNED

# Version of this interface: bumped when entries are added (1: the first
# release; 2: pos_model_jacobian and the POS_JACOBIAN_* frames).
cdef enum:
    POS_CAPI_VERSION "NINPOS_POS_CAPI_VERSION" = 2


# -- handles (need the GIL) -------------------------------------------------------------

# The node of a Coordsys; NULL for a WCS handle or the ``WCS`` sentinel (no error
# set) and NULL with TypeError for any other object.  The pointer is valid
# while the caller keeps a reference to ``cs`` (or to any handle on that node
# or on a descendant).
cdef pos_node_t* pos_coordsys_node(object cs) except? NULL

# The traits kind of a Coordsys (also of a WCS handle: Rigid3 for ``WCS``);
# -1 with TypeError for any other object.
cdef int pos_coordsys_kind(object cs) except -1

# Raise the Python exception the Python API uses for ``status`` (takes the
# GIL): HopLimitExceededError, ValueError (bad or singular transform, bad
# argument), TypeError (POS_ERR_KIND), MemoryError, ExtrapolationError
# (POS_ERR_EXTRAPOLATION).  Returns 0 for POS_OK.
cdef int pos_raise_status(int status, long hop_limit, const char* what) except -1 nogil


# -- walks (no GIL, no Python object touched) -------------------------------------------

# The build-time default hop limit (``ninpos.pos_offset_default_hop_limit``).
cdef long pos_default_hop_limit() noexcept nogil

# out16 = transform from ``n`` to the world (NULL ``n``: the identity).
# POS_ERR_HOP_LIMIT if more than ``hop_limit`` hops are needed, POS_ERR_ARG for
# hop_limit < 0; ``out16`` is unchanged after an error.
cdef int pos_walk(const pos_node_t* n, long hop_limit, double* out16) noexcept nogil

# out16 = transform from ``src`` to ``dst`` (NULL: the world) through their
# lowest common ancestor; each side counts its own hops.  POS_ERR_KIND across
# traits, POS_ERR_SINGULAR if the affine inverse fails.
cdef int pos_map(pos_node_t* src, pos_node_t* dst, long hop_limit, double* out16) noexcept nogil

# Checked variants: raise as the Python API does (HopLimitExceededError, ...)
# instead of returning a status; take the GIL only to raise.
cdef int pos_walk_checked(const pos_node_t* n, long hop_limit, double* out16) except -1 nogil
cdef int pos_map_checked(pos_node_t* src, pos_node_t* dst, long hop_limit,
                         double* out16) except -1 nogil


# -- 4x4 kernels on row-major double[16] (last row 0 0 0 1) -----------------------------

# out16 = a16 @ b16 (a after b); ``out16`` may alias either input.
cdef void pos_compose(double* out16, const double* a16, const double* b16) noexcept nogil
# out16 = inverse of m16 for ``kind`` (rigid kinds transpose; POS_AFFINE3 is a
# general inverse: POS_ERR_SINGULAR, out16 untouched); may alias.
cdef int pos_invert(double* out16, const double* m16, int kind) noexcept nogil
# Status of m16 as a transform of ``kind`` (POS_OK if a node may hold it).
cdef int pos_check(const double* m16, int kind) noexcept nogil

# Map ``n`` points (or free vectors, ``vector != 0``: no translation) stored
# as rows of 3 contiguous values: out[i] = R in[i] + t.  ``out`` may be ``in``.
# The kernel of C-contiguous CoordClouds (the same bits): the float32 variant
# computes in float32, the transform rounded to float32 once.  POS_ERR_ARG for n < 0.
cdef int pos_map_points_d(const double* inp, double* out, Py_ssize_t n,
                          const double* m16, int vector) noexcept nogil
cdef int pos_map_points_f(const float* inp, float* out, Py_ssize_t n,
                          const double* m16, int vector) noexcept nogil


# -- node state -------------------------------------------------------------------------

# Copy the local transform (node -> parent) into out16; POS_ERR_ARG for NULL.
cdef int pos_get_local(const pos_node_t* n, double* out16) noexcept nogil
# Move the node: validate m16 with pos_check for the node's kind (node
# unchanged on error, the status returned), then store it and bump its
# version.  Takes the GIL briefly to order the version with Python mutations.
cdef int pos_set_local(pos_node_t* n, const double* m16) noexcept nogil
# Lock (cache the walk to the world; a locked node keeps its cache) and
# unlock; both bump the version when they change the state (GIL taken briefly).
cdef int pos_lock(pos_node_t* n, long hop_limit) noexcept nogil
cdef int pos_unlock(pos_node_t* n) noexcept nogil
cdef int pos_is_locked(const pos_node_t* n) noexcept nogil      # 0 for NULL

# The node's version (the global epoch at its last move, re-parent, lock or
# unlock; 0 for NULL) and the current epoch: nothing changed anywhere while
# pos_epoch() is unchanged.
cdef unsigned long long pos_version(const pos_node_t* n) noexcept nogil
cdef unsigned long long pos_epoch() noexcept nogil

# Nodes from ``n`` up to the world (0 for NULL); may fill depth caches.
cdef Py_ssize_t pos_depth(pos_node_t* n) noexcept nogil
# Traits kind of the node (POS_RIGID3, ...), -1 for NULL.
cdef int pos_kind(const pos_node_t* n) noexcept nogil
# The parent node (NULL: the parent is the world, or ``n`` is NULL).
cdef pos_node_t* pos_parent(const pos_node_t* n) noexcept nogil


# -- registries and robot models (Frames, Model) ----------------------------------------

# The handle of a ``Frames`` (or ``Model``); NULL with TypeError for any other
# object.  Borrowed: valid while the caller keeps a reference to ``frames``.
cdef pos_frames_t* pos_frames_handle(object frames) except NULL

# Number of frames (``len(frames)``: the n of pos_frames_poses) and, for a
# Model, of joint values (``model.nq``; -1 for a Frames that is no Model);
# -1 for NULL.  Both take the GIL briefly.
cdef Py_ssize_t pos_frames_count(pos_frames_t* fr) noexcept nogil
cdef Py_ssize_t pos_model_nq(pos_frames_t* fr) noexcept nogil

# World poses of every frame, in ``iter(frames)`` order, into ``out`` (n * 16
# doubles, row-major 4x4 each): ``frames.poses()``.  Takes the GIL to copy
# what the pass reads, and composes without it.  POS_ERR_ARG for NULL or when
# ``n`` is not pos_frames_count (out untouched).
cdef int pos_frames_poses(pos_frames_t* fr, double* out, Py_ssize_t n) noexcept nogil

# ``model.set_q(q)`` from ``nq`` doubles: POS_ERR_ARG for NULL, a Frames
# that is no Model or a wrong ``nq``, POS_ERR_NONFINITE for NaN or inf, a
# joint transform that would not be finite or a zero quaternion of a free or
# ball joint (the model unchanged).  Checks without the GIL, takes it briefly to write.
cdef int pos_model_set_q(pos_frames_t* fr, const double* q, Py_ssize_t nq) noexcept nogil

# The geometric Jacobian of frame ``k`` (its position in ``iter(model)``: the
# row of pos_frames_poses) for ``nq`` joint values ``q`` (NULL: the present
# q; ``nq`` is the model's either way), into ``out`` (6 * nv doubles,
# row-major (6, nv), linear rows first: one column per velocity coordinate,
# ``model.nv <= nq``, so 6 * nq doubles are always room enough), in
# ``frame`` (POS_JACOBIAN_WORLD, _LOCAL or _ALIGNED):
# ``model.jacobian(model.names[k], q, frame=...)``.  POS_ERR_ARG for NULL
# ``fr`` or ``out``, a Frames that is no Model, a wrong ``nq``, ``k``
# outside [0, n) or a bad ``frame``; POS_ERR_NONFINITE for NaN or inf in
# ``q``, a zero quaternion of a free or ball joint on the frame's path or a
# joint transform that would not be finite.  ``out`` is untouched after an
# error.  Takes the GIL to copy the frame's path and
# computes with it (a single configuration costs less than releasing it).
cdef int pos_model_jacobian(pos_frames_t* fr, Py_ssize_t k, const double* q, Py_ssize_t nq,
                            int frame, double* out) noexcept nogil


# -- stamped walks (time: histories of samples) -----------------------------------------

# out16 = transform from ``src`` to ``dst`` (NULL: the world) at time ``t``,
# float seconds: ``mapCS(a, b, hop_limit, stamp=t)``.  Each node on the path
# contributes its transform at ``t`` (``tf_at``: a node without samples is
# static); locks play no part.  POS_ERR_EXTRAPOLATION when a node holds no
# data at ``t``; POS_ERR_ARG for a NaN or infinite ``t``, hop_limit < 0 or a
# NULL out16; else as pos_map.  ``out16`` is unchanged after an error.  No GIL
# taken: besides pos_map's contract, no thread may record, clear or prune
# samples (set_tf, cache_time, clear_history, set_q(stamp=)) on a node of the
# path meanwhile, since that may move the samples being read.
cdef int pos_map_at(pos_node_t* src, pos_node_t* dst, double t, long hop_limit,
                    double* out16) noexcept nogil
# Checked variant: raises as the Python API (ExtrapolationError, ...).
cdef int pos_map_at_checked(pos_node_t* src, pos_node_t* dst, double t, long hop_limit,
                            double* out16) except -1 nogil

# The transforms from ``src`` to ``dst`` at each of the ``T`` stamps into
# ``out`` (T * 16 doubles, row-major 4x4 each: the embedding of every kind, as
# pos_map writes): ``ninpos.tf_series(a, b, stamps)``, default hop limit.
# Takes the GIL to copy the stamps and the samples the path needs, then walks
# without it: safe against Python threads recording samples meanwhile; the
# caller keeps a handle on both ends and ``stamps``/``out`` valid.
# POS_ERR_ARG for T < 0, NULL stamps or out (T > 0), or a NaN or infinite
# stamp; POS_ERR_EXTRAPOLATION, POS_ERR_KIND, POS_ERR_HOP_LIMIT,
# POS_ERR_SINGULAR, POS_ERR_NOMEM.  ``out`` is untouched after an error.
cdef int pos_tf_series(pos_node_t* src, pos_node_t* dst, const double* stamps,
                       Py_ssize_t T, double* out) noexcept nogil
