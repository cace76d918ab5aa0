# cython: language_level=3
"""The registry of named frames in C: the structure ``Frames`` and ``Model`` keep.

A ``Registry`` (the base class of ``Frames``) holds one ``pos_slot`` per
frame, in registration order (ninpos/src/pos_registry.h): the frame's node,
its parent slot and its children as a linked list, so that ``fr[name]``,
``parent_of``, adding and re-parenting are O(1), ``children_of(x)`` and
``remove(x)`` O(1 + children of x), and the drawings and pickling O(n).  The
parents-first order that ``poses()`` walks (the *plan*) is rebuilt only after
the structure changed.

Threads (docs/threading.md).  Every call takes the registry's lock for its
critical section, and a critical section never runs Python code of anybody
else's: what it allocates as Python objects (new nodes, output arrays) is
allocated before, and what it reads of the nodes is read in C, so that
under the GIL nothing else runs between the first read and the last write.
A frame re-parented behind the registry's back (a direct
``Coordsys.set_parent``) is noticed through ``node_reparents()``, the count
of re-parentings anywhere, and the parents are read again.  The poses of
the present or at a stamp are one pass under the lock, reading each node
once where it lies (a copy first and a pass without the GIL after cost 1.4x
as much at 1e5 frames: the copy is a second trip through memory); the
poses for joint values, ``poses(Q)``, copy what they need under the lock
and compute without the GIL, in chunks that answer Ctrl-C.

A model's joints are ``pos_joint`` rows (revolute, prismatic, free, planar,
ball: each reads its values of ``q`` from ``qi``, and fills the Jacobian
columns from ``vi``): ``set_q`` writes each moving link's local transform
``origin @ motion(values)`` from C, ``poses(Q)`` computes world poses for
many configurations without touching the nodes, and ``jacobian`` the
columns of a frame's path; ``_joint_motion_sc`` is the one rule from a row
and ``q`` to that motion, for all three (``_joint_local`` for the first
two).
"""

cimport cython
cimport numpy as cnp
from cpython.dict cimport PyDict_GetItem
from cpython.ref cimport PyObject
from cpython.exc cimport PyErr_CheckSignals
from cpython.mem cimport PyMem_Free, PyMem_Malloc, PyMem_RawFree, PyMem_RawMalloc, PyMem_Realloc
from cpython.pythread cimport (
    NOWAIT_LOCK,
    WAIT_LOCK,
    PyThread_acquire_lock,
    PyThread_allocate_lock,
    PyThread_free_lock,
    PyThread_release_lock,
)
from libc.math cimport fabs, isfinite
from libc.stdint cimport uint64_t
from libc.string cimport memcpy, memset

from ninpos._coordsys cimport Coordsys, coordsys_from_node, coordsys_map_at
from ninpos._kernels cimport (
    POS_ERR_EXTRAPOLATION,
    POS_ERR_HOP_LIMIT,
    POS_OK,
    tf_compose,
    tf_copy,
    tf_identity,
)
from ninpos._node cimport (
    POS_HISTORY_DEFAULT_CACHE_TIME,
    Node,
    node_attach,
    node_history,
    node_map_at,
    node_new,
    node_path,
    node_reparents,
    node_tf_at,
    node_touch,
    node_walk,
    pos_history,
    pos_history_clear,
    pos_history_insert,
    pos_hop,
    pos_simd_level,
)
from ninpos._status cimport POS_NO_HOP_LIMIT, as_stamp, raise_status
from ninpos.traits cimport Traits, traits_of_kind

import numpy as np

cnp.import_array()

cdef extern from "ninpos/src/pos_rotations.h":
    void pos_about_axis_sc(double* out16, const double* unit_axis3, double s,
                           double c) noexcept nogil
    void pos_quat_to_tf(double* out16, const double* q) noexcept nogil
    int pos_quat_normalize(double* out4, const double* q, int scalar_first) noexcept nogil

cdef extern from "ninpos/src/pos_sincos.h" nogil:
    double POS_SINCOS_MAX
    void pos_sincos(double x, double* s, double* c)
    void pos_sincos_n_simd(const double* x, double* s, double* c, long n, int simd)

cdef extern from "ninpos/src/pos_registry.h":
    void POS_PREFETCH_NODE(const void* p) noexcept nogil

cdef extern from "ninpos/src/pos_jacobian.h" nogil:
    int POS_JAC4        # 1: pos_jac4 is AVX code (call it at SIMD level >= 1), 0: a stub
    void pos_jac4(double* out, Py_ssize_t nv, Py_ssize_t nk, const pos_joint* rows,
                  const double* tail, const double* q, Py_ssize_t nq, const double* ss,
                  const double* cs, Py_ssize_t sstride, int world, int local, double* work)

cdef extern from "ninpos/src/pos_poses.h" nogil:
    int POS_POSES4      # 1: pos_poses4 is AVX code (call it at SIMD level >= 1), 0: a stub
    void pos_poses4(double* out, Py_ssize_t n, const Py_ssize_t* ppos, const Py_ssize_t* jrow,
                    const pos_joint* rows, const double* fix, const double* q, Py_ssize_t nq,
                    const double* ss, const double* cs, const double* ql, double* work,
                    const Py_ssize_t* sel, Py_ssize_t nsel, const unsigned char* need)

# The frames poses(Q, names=) writes: the others are computed only where
# a selected one needs them (by the lanes) or into a scratch (one by one).
cdef struct _pick:
    const Py_ssize_t* sel      # output i is position sel[i]
    Py_ssize_t nsel            # outputs a configuration
    const unsigned char* need  # _need: nonzero for sel and their ancestors
    double* tmp                # room for one configuration's n poses

cdef enum:
    _AHEAD = 8          # nodes prefetched ahead of a pass
    _SMALL_JOINTS = 64  # joint rows whose transforms set_q keeps on the stack
    _NOGIL_MIN = 256    # joint columns above which jacobian() releases the GIL
    _CHUNK = 4096       # configurations of poses(Q) between two looks at Ctrl-C
    _JAC_SMALL = 32     # positions on a Jacobian's path kept on the stack
    _SC_BLOCK = 64      # configurations of jacobian(Q) whose sines are computed together

# What a fill returns: done, the registry changed size since the caller
# allocated, or a node was re-parented behind the registry's back since it
# last looked (read the parents again); POS_ERR_* codes besides.
cdef enum:
    _DONE = 0
    _RESIZED = -1
    _STALE = -2
    _NO_DATA = -3


#: ``Model.jacobian``'s ``frame``: its code (JAC_* of _registry.pxd).
cdef dict _JAC_FRAMES = {"world": JAC_WORLD, "local": JAC_LOCAL, "aligned": JAC_ALIGNED}
JACOBIAN_FRAMES = _JAC_FRAMES

#: The joint types that move: their row type (POS_JOINT_* of
#: ninpos/src/pos_registry.h, declared once there) for ``Registry.joints``.
#: "ball" comes from other formats than URDF.
JOINT_CODES = {"revolute": POS_JOINT_REVOLUTE, "continuous": POS_JOINT_REVOLUTE,
               "prismatic": POS_JOINT_PRISMATIC, "floating": POS_JOINT_FREE,
               "planar": POS_JOINT_PLANAR, "ball": POS_JOINT_BALL}


cdef inline double* _f64(cnp.ndarray a) noexcept:
    return <double*>cnp.PyArray_DATA(a)


cdef inline int _jac_frame_code(str frame) noexcept:
    """The code of the Jacobian frame named ``frame`` (JACOBIAN_FRAMES), -1
    for another name."""
    cdef PyObject* code = PyDict_GetItem(_JAC_FRAMES, frame)     # borrowed, no error
    return -1 if code == NULL else <int><long>(<object>code)


cdef inline bint _unit_quat(double* out4, const double* q) noexcept nogil:
    """``out4`` = the quaternion ``q`` (x y z w) normalised, scaled by its
    largest magnitude first so that the norm neither overflows nor
    underflows; False for a zero quaternion."""
    cdef double big = 0.0, a
    cdef double s[4]
    cdef int i
    for i in range(4):
        a = fabs(q[i])
        if a > big:
            big = a
    if not big > 0.0:
        return False
    for i in range(4):
        s[i] = q[i] / big
    return pos_quat_normalize(out4, s, 0) == POS_OK


cdef inline void _rmul_rot(double* m, const double* r) noexcept nogil:
    """``m[:3, :3] = m[:3, :3] @ r[:3, :3]`` (``r`` a 4x4, row-major; the
    translation of ``m`` unchanged)."""
    cdef double a0, a1, a2
    cdef int i
    for i in range(0, 12, 4):
        a0 = m[i]
        a1 = m[i + 1]
        a2 = m[i + 2]
        m[i] = a0 * r[0] + a1 * r[4] + a2 * r[8]
        m[i + 1] = a0 * r[1] + a1 * r[5] + a2 * r[9]
        m[i + 2] = a0 * r[2] + a1 * r[6] + a2 * r[10]


cdef inline void _rmul_turn(double* m, int i, int j, double s, double c) noexcept nogil:
    """``m[:3, :3] = m[:3, :3] @`` the rotation by ``atan2(s, c)`` about
    ``e_k`` for ``(i, j, k)`` a cyclic order of ``(0, 1, 2)``: only columns
    ``i`` and ``j`` change (``e_i -> c e_i + s e_j``)."""
    cdef double a, b
    cdef int r
    for r in range(0, 12, 4):
        a = m[r + i]
        b = m[r + j]
        m[r + i] = c * a + s * b
        m[r + j] = c * b - s * a


cdef inline void _rmul_move(double* m, double x, double y, double z) noexcept nogil:
    """``m = m @ [I | (x, y, z)]``."""
    m[3] += m[0] * x + m[1] * y + m[2] * z
    m[7] += m[4] * x + m[5] * y + m[6] * z
    m[11] += m[8] * x + m[9] * y + m[10] * z


cdef inline void _rmul_about(double* m, const double* axis, double s, double c) noexcept nogil:
    """``m[:3, :3] = m[:3, :3] @`` the rotation about the unit ``axis`` by
    the angle of sine ``s`` and cosine ``c``: two columns for an axis along
    ``+-x``, ``+-y`` or ``+-z`` (the rotation's other entries are exact
    zeros and ones), the whole product otherwise."""
    cdef double r[16]
    if axis[1] == 0.0 and axis[2] == 0.0:
        _rmul_turn(m, 1, 2, s * axis[0], c)
    elif axis[2] == 0.0 and axis[0] == 0.0:
        _rmul_turn(m, 2, 0, s * axis[1], c)
    elif axis[0] == 0.0 and axis[1] == 0.0:
        _rmul_turn(m, 0, 1, s * axis[2], c)
    else:
        pos_about_axis_sc(r, axis, s, c)
        _rmul_rot(m, r)


cdef inline bint _joint_angle(const pos_joint* j, const double* q, double* x) noexcept nogil:
    """The angle of joint row ``j`` for the configuration ``q`` into ``x``
    (revolute: ``mult * q[qi] + offset``; planar: ``theta``): True; False
    for the rows without one."""
    if j.type == POS_JOINT_REVOLUTE:
        x[0] = j.mult * q[j.qi] + j.offset
        return True
    if j.type == POS_JOINT_PLANAR:
        x[0] = q[j.qi + 2]
        return True
    return False


cdef inline bint _joint_motion_sc(double* m, const pos_joint* j, const double* q, double s,
                                  double c) noexcept nogil:
    """``m = m @ motion`` of joint row ``j`` for the configuration ``q``
    (the row reads ``q[j.qi .. j.qi + j.nqv]``), ``s`` and ``c`` the sine
    and cosine of its angle (``_joint_angle``; unused without one): the one
    rule from joint values to a motion in the joint frame.  False when the
    values give no motion (``m`` then unchanged or not finite): a
    non-finite joint value (a mimic's ``mult * q + offset`` overflowing:
    its sine is NaN) or a zero quaternion."""
    cdef double r[16]
    cdef double u[4]
    cdef const double* v = q + j.qi
    cdef double x
    if j.type == POS_JOINT_REVOLUTE:
        _rmul_about(m, j.axis, s, c)
        return isfinite(s)
    if j.type == POS_JOINT_PRISMATIC:
        x = j.mult * v[0] + j.offset
        _rmul_move(m, x * j.axis[0], x * j.axis[1], x * j.axis[2])
        return isfinite(x)
    if j.type == POS_JOINT_PLANAR:
        # Pinocchio's JointModelPlanar: [Rz(theta) | (x, y, 0)], x y first.
        _rmul_move(m, v[0], v[1], 0.0)
        _rmul_turn(m, 0, 1, s, c)
        return True
    # free ([R(quat) | (x, y, z)]) and ball ([R(quat) | 0])
    if not _unit_quat(u, v + 3 if j.type == POS_JOINT_FREE else v):
        return False
    if j.type == POS_JOINT_FREE:
        _rmul_move(m, v[0], v[1], v[2])
    pos_quat_to_tf(r, u)
    _rmul_rot(m, r)
    return True


cdef inline bint _joint_motion(double* m, const pos_joint* j, const double* q) noexcept nogil:
    """``_joint_motion_sc`` with the sine and cosine of the row's angle."""
    cdef double x = 0.0, s = 0.0, c = 1.0
    if _joint_angle(j, q, &x):
        pos_sincos(x, &s, &c)
        if not fabs(x) <= POS_SINCOS_MAX:
            pos_zeroupper()     # libm's sin and cos took that path: see pos_registry.h
    return _joint_motion_sc(m, j, q, s, c)


cdef inline bint _joint_local(double* out, const pos_joint* j, const double* q) noexcept nogil:
    """``out`` = origin @ motion of joint row ``j`` for the configuration
    ``q`` (``_joint_motion``); False when the values give no motion (``out``
    is then the origin, or not finite)."""
    tf_copy(out, j.origin)
    return _joint_motion(out, j, q)


cdef inline Py_ssize_t _joint_nqv(int jtype) noexcept nogil:
    """Values of q a joint of type ``jtype`` reads; -1 for an unknown type."""
    if jtype == POS_JOINT_REVOLUTE or jtype == POS_JOINT_PRISMATIC:
        return 1
    if jtype == POS_JOINT_FREE:
        return 7
    if jtype == POS_JOINT_PLANAR:
        return 3
    if jtype == POS_JOINT_BALL:
        return 4
    return -1


cdef inline Py_ssize_t _joint_nvv(int jtype) noexcept nogil:
    """Velocity coordinates of a joint of type ``jtype`` (Pinocchio's nv:
    free 6, planar 3, ball 3, else 1)."""
    if jtype == POS_JOINT_FREE:
        return 6
    if jtype == POS_JOINT_PLANAR or jtype == POS_JOINT_BALL:
        return 3
    return 1


#: Values of q each moving joint type reads (``_joint_nqv``).
JOINT_NQ = {name: _joint_nqv(code) for name, code in JOINT_CODES.items()}
#: Velocity coordinates of each moving joint type (``_joint_nvv``).
JOINT_NV = {name: _joint_nvv(code) for name, code in JOINT_CODES.items()}


cdef inline void _own_q(double* dst, const pos_joint* j, const double* q) noexcept nogil:
    """``dst[j.qi ..]`` = the row's own values of ``q``, quaternions
    normalised (checked by ``_joint_local`` first)."""
    cdef Py_ssize_t i
    for i in range(j.nqv):
        dst[j.qi + i] = q[j.qi + i]
    if j.type == POS_JOINT_FREE:
        _unit_quat(dst + j.qi + 3, q + j.qi + 3)
    elif j.type == POS_JOINT_BALL:
        _unit_quat(dst + j.qi, q + j.qi)


cdef inline bint _finite16(const double* m) noexcept nogil:
    cdef int i
    for i in range(16):
        if not isfinite(m[i]):
            return False
    return True


cdef inline long _present_hops(const pos_node* n) noexcept nogil:
    """Hops of the present walk from ``n`` to the world: the unlocked nodes
    up to the first locked one (whose cache ends the walk) or the world."""
    cdef long h = 0
    while n != NULL and not n.locked:
        h += 1
        n = n.parent
    return h


cdef inline long _all_hops(const pos_node* n) noexcept nogil:
    """Hops of a stamped walk from ``n`` to the world (locks play no part)."""
    cdef long h = 0
    while n != NULL:
        h += 1
        n = n.parent
    return h


cdef int _walk_at(pos_node* n, double t, long hop_limit, double* out) noexcept nogil:
    """``out`` = the stamped walk of ``n`` to the world at ``t``; a status."""
    cdef pos_hop buf[32]
    cdef pos_hop* hops = buf
    cdef Py_ssize_t na = 0, nb = 0, failed = 0
    cdef int rc = node_path(n, NULL, hop_limit, buf, 32, &hops, &na, &nb)
    if rc == POS_OK:
        rc = node_map_at(hops, na, nb, t, n.kind, out, &failed)
    if hops != buf:
        PyMem_RawFree(hops)
    return rc


#: ``cache_time`` of a new frame, as tf2: the C default (pos_history.h).
DEFAULT_CACHE_TIME = POS_HISTORY_DEFAULT_CACHE_TIME


@cython.auto_pickle(False)
cdef class Registry:
    """Names, nodes and structure of a registry of frames (see the module
    docstring); ``Frames`` is its Python face."""
    # (attributes in _registry.pxd)

    def __cinit__(self, *args, **kwargs):
        self.lock = PyThread_allocate_lock()
        if self.lock == NULL:
            raise MemoryError()
        self.handles = []
        self.slot_names = []
        self.slot_of = {}
        self.slot_of_node = {}
        self.seen_reparents = node_reparents()
        self.version = 1
        self.plan_version = 0

    def __dealloc__(self):
        PyMem_Free(self.slots)
        PyMem_Free(self.plan)
        PyMem_Free(self.pos_of)
        PyMem_Free(self.joints)
        PyMem_Free(self.q)
        if self.lock != NULL:
            PyThread_free_lock(self.lock)

    # -- the lock -------------------------------------------------------------------------

    cdef int _lock(self) except -1:
        if PyThread_acquire_lock(self.lock, NOWAIT_LOCK):
            return 0
        with nogil:             # held by another thread: wait without the GIL
            PyThread_acquire_lock(self.lock, WAIT_LOCK)
        return 0

    cdef void _unlock(self) noexcept:
        PyThread_release_lock(self.lock)

    # -- slots ----------------------------------------------------------------------------

    cdef int _grow(self, Py_ssize_t need) except -1:
        if need <= self.cap:
            return 0
        cdef Py_ssize_t cap = max(need, 2 * self.cap, 16)
        cdef pos_slot* s = <pos_slot*>PyMem_Realloc(self.slots, cap * sizeof(pos_slot))
        if s == NULL:
            raise MemoryError()
        self.slots = s
        self.cap = cap
        return 0

    cdef void _link(self, Py_ssize_t s, Py_ssize_t p) noexcept:
        """Make slot ``s`` a child of slot ``p`` (-1: of none)."""
        cdef pos_slot* sl = &self.slots[s]
        sl.parent = p
        sl.prev_kid = -1
        sl.next_kid = -1
        if p < 0:
            return
        sl.next_kid = self.slots[p].first_kid
        if sl.next_kid >= 0:
            self.slots[sl.next_kid].prev_kid = s
        self.slots[p].first_kid = s
        if p > s:
            self.ninv += 1

    cdef void _unlink(self, Py_ssize_t s) noexcept:
        cdef pos_slot* sl = &self.slots[s]
        cdef Py_ssize_t p = sl.parent
        if p < 0:
            return
        if sl.prev_kid >= 0:
            self.slots[sl.prev_kid].next_kid = sl.next_kid
        else:
            self.slots[p].first_kid = sl.next_kid
        if sl.next_kid >= 0:
            self.slots[sl.next_kid].prev_kid = sl.prev_kid
        if p > s:
            self.ninv -= 1
        sl.parent = -1
        sl.prev_kid = -1
        sl.next_kid = -1

    cdef Py_ssize_t _append(self, str name, Coordsys cs, Py_ssize_t parent,
                            bint unconnected) except -1:
        """A new slot for ``cs`` (whose node is already under ``parent``'s, or
        outside the registry for ``parent`` -1).  Under the lock."""
        self._grow(self.nslots + 1)
        cdef Py_ssize_t s = self.nslots
        cdef pos_slot* sl = &self.slots[s]
        sl.node = &cs.node.c if cs.node is not None else NULL
        sl.up = sl.node.parent if sl.node != NULL else NULL
        sl.first_kid = -1
        sl.jrow = -1
        sl.flags = POS_SLOT_LIVE | (POS_SLOT_UNCONNECTED if unconnected else 0)
        self._link(s, parent)
        self.handles.append(cs)
        self.slot_names.append(name)
        self.slot_of[name] = s
        self.slot_of_node[cs.node] = s
        self.nslots += 1
        self.nlive += 1
        self.version += 1
        return s

    cdef Py_ssize_t _slot(self, object name, str what) except -1:
        """The slot of ``name``; ``KeyError`` naming ``what`` if unknown."""
        cdef object s = None
        if type(name) is str:
            s = self.slot_of.get(name)
        elif isinstance(name, str):             # numpy.str_ and the like
            s = self.slot_of.get(str(name))
        if s is None:
            raise KeyError(f"unknown {what} {name!r}")
        return <Py_ssize_t>s

    cdef int _rescan(self) except -1:
        """Read every frame's parent from its node again (a direct
        ``Coordsys.set_parent`` moved one).  Under the lock."""
        cdef Py_ssize_t s, p
        cdef pos_slot* sl
        for s in range(self.nslots):
            sl = &self.slots[s]
            if not (sl.flags & POS_SLOT_LIVE) or sl.node == NULL or sl.node.parent == sl.up:
                continue
            p = self.slot_of_node.get((<Coordsys>self.handles[s]).node.parent, -1)
            self._unlink(s)
            self._link(s, p)
            sl.up = sl.node.parent
            self.version += 1
        return 0

    cdef int _sync(self) except -1:
        cdef uint64_t now = node_reparents()
        if now != self.seen_reparents:
            self._rescan()
            self.seen_reparents = now
        return 0

    cdef int _compact(self) except -1:
        """Drop the dead slots, keeping the order of the live ones.  Under
        the lock; slots held by a caller are invalid afterwards."""
        cdef Py_ssize_t* new = <Py_ssize_t*>PyMem_Malloc(max(self.nslots, 1) * sizeof(Py_ssize_t))
        if new == NULL:
            raise MemoryError()
        cdef Py_ssize_t s, k = 0, j
        cdef pos_slot* sl
        for s in range(self.nslots):
            new[s] = k if self.slots[s].flags & POS_SLOT_LIVE else -1
            if new[s] >= 0:
                k += 1
        cdef list handles = []
        cdef list names = []
        for s in range(self.nslots):
            if new[s] < 0:
                continue
            sl = &self.slots[s]
            if sl.parent >= 0:
                sl.parent = new[sl.parent]
            if sl.first_kid >= 0:
                sl.first_kid = new[sl.first_kid]
            if sl.next_kid >= 0:
                sl.next_kid = new[sl.next_kid]
            if sl.prev_kid >= 0:
                sl.prev_kid = new[sl.prev_kid]
            self.slots[new[s]] = sl[0]
            handles.append(self.handles[s])
            names.append(self.slot_names[s])
        for j in range(self.nj):
            self.joints[j].slot = new[self.joints[j].slot]
        PyMem_Free(new)
        self.nslots = k
        self.handles = handles
        self.slot_names = names
        self.slot_of = {name: i for i, name in enumerate(names)}
        self.slot_of_node = {(<Coordsys>cs).node: i for i, cs in enumerate(handles)}
        self.ninv = 0
        for s in range(k):
            if 0 <= s < self.slots[s].parent:
                self.ninv += 1
        self.version += 1
        return 0

    # -- the plan -------------------------------------------------------------------------

    cdef int _ensure_plan(self) except -1:
        """Positions parents first: registration order wherever that puts
        parents first (always, unless frames were re-parented under frames
        registered after them), else the topological order that keeps it as
        far as possible (each step takes the earliest registered frame whose
        parent is placed).  Under the lock; no recursion."""
        if self.plan_version == self.version:
            return 0
        cdef Py_ssize_t n = self.nlive, s, k = 0, p
        if self.plan_cap < max(self.nslots, 1):
            PyMem_Free(self.plan)
            PyMem_Free(self.pos_of)
            self.plan = NULL
            self.pos_of = NULL
            self.plan_cap = 0
            self.plan = <pos_plan*>PyMem_Malloc(max(self.nslots, 1) * sizeof(pos_plan))
            self.pos_of = <Py_ssize_t*>PyMem_Malloc(max(self.nslots, 1) * sizeof(Py_ssize_t))
            if self.plan == NULL or self.pos_of == NULL:
                raise MemoryError()
            self.plan_cap = max(self.nslots, 1)
        if self.ninv == 0:
            for s in range(self.nslots):
                if self.slots[s].flags & POS_SLOT_LIVE:
                    self.pos_of[s] = k
                    self.plan[k].slot = s
                    k += 1
                else:
                    self.pos_of[s] = -1
        else:
            self._topological()
        cdef pos_slot* sl
        for k in range(n):
            sl = &self.slots[self.plan[k].slot]
            p = sl.parent
            # A parent that is a WCS handle adds nothing: its child's walk is
            # its local transform, so the child is a root of the pass.
            self.plan[k].ppos = self.pos_of[p] if p >= 0 and self.slots[p].node != NULL else -1
            self.plan[k].node = sl.node         # what a pass reads, in order
            self.plan[k].up = sl.up
        self.plan_version = self.version
        return 0

    cdef int _topological(self) except -1:
        """The plan's slots in earliest-registered topological order
        (``_parents_first`` over the live slots)."""
        cdef Py_ssize_t n = max(self.nslots, 1), s, k
        cdef Py_ssize_t* par = <Py_ssize_t*>PyMem_Malloc(2 * n * sizeof(Py_ssize_t))
        if par == NULL:
            raise MemoryError()
        cdef Py_ssize_t* order = par + n
        for s in range(self.nslots):
            par[s] = self.slots[s].parent if self.slots[s].flags & POS_SLOT_LIVE else -2
        cdef Py_ssize_t placed = _parents_first(self.nslots, par, order)
        if placed < 0:                  # out of memory: the plan is left as it was
            PyMem_Free(par)
            raise MemoryError()
        for s in range(self.nslots):
            self.pos_of[s] = -1
        for k in range(placed):
            self.pos_of[order[k]] = k
            self.plan[k].slot = order[k]
        PyMem_Free(par)
        return 0

    # -- queries (Python layer) ------------------------------------------------------------

    def _reg_len(self):
        return self.nlive

    def _reg_get(self, name, what="frame"):
        """The ``Coordsys`` of ``name`` (``KeyError`` naming ``what``)."""
        cdef object s
        if type(name) is str:
            # Two C-API reads of objects only a locked call replaces: no
            # other thread runs between them (nor any Python code).
            s = self.slot_of.get(name)
            if s is not None:
                return self.handles[<Py_ssize_t>s]
        self._lock()
        try:
            return self.handles[self._slot(name, what)]
        finally:
            self._unlock()

    def _reg_contains(self, name):
        if type(name) is not str:
            return isinstance(name, str) and str(name) in self.slot_of
        return name in self.slot_of         # one C-API read: atomic under the GIL

    def _reg_name_of(self, cs):
        """The name under which ``cs``'s node is registered, or None."""
        if not isinstance(cs, Coordsys):
            return None
        self._lock()
        try:
            s = self.slot_of_node.get((<Coordsys>cs).node)
            return None if s is None else self.slot_names[s]
        finally:
            self._unlock()

    def _reg_parent_of(self, name):
        """Name of the registered parent, or None."""
        cdef Py_ssize_t s, p
        self._lock()
        try:
            s = self._slot(name, "frame")
            self._sync()
            p = self.slots[s].parent
            return self.slot_names[p] if p >= 0 else None
        finally:
            self._unlock()

    def _reg_children_of(self, name):
        """Names of the children of ``name``, in iteration order."""
        cdef Py_ssize_t s, c
        self._lock()
        try:
            s = self._slot(name, "frame")
            self._sync()
            self._ensure_plan()
            kids = []
            c = self.slots[s].first_kid
            while c >= 0:
                kids.append((self.pos_of[c], c))
                c = self.slots[c].next_kid
            kids.sort()
            return [self.slot_names[c] for _, c in kids]
        finally:
            self._unlock()

    def _reg_is_connected(self, name):
        self._lock()
        try:
            return not self.slots[self._slot(name, "frame")].flags & POS_SLOT_UNCONNECTED
        finally:
            self._unlock()

    def _reg_forest(self, bint states=False):
        """One state of the registry, in iteration order: ``(names, parent
        positions (-1: none), handles, unconnected flags)``, and with
        ``states`` the pickled state of each node (None for a WCS handle),
        taken in the same step."""
        cdef Py_ssize_t k, s, p
        self._lock()
        try:
            self._sync()
            self._ensure_plan()
            names = []
            parents = []
            handles = []
            unconnected = []
            for k in range(self.nlive):
                s = self.plan[k].slot
                p = self.slots[s].parent
                names.append(self.slot_names[s])
                parents.append(self.pos_of[p] if p >= 0 else -1)
                handles.append(self.handles[s])
                unconnected.append(bool(self.slots[s].flags & POS_SLOT_UNCONNECTED))
            if not states:
                return names, parents, handles, unconnected
            node_states = [None if (<Coordsys>cs).node is None
                           else (<Coordsys>cs).node.__reduce__()[1] for cs in handles]
            return names, parents, handles, unconnected, node_states
        finally:
            self._unlock()

    def _reg_names(self):
        cdef Py_ssize_t k
        self._lock()
        try:
            self._sync()
            self._ensure_plan()
            return [self.slot_names[self.plan[k].slot] for k in range(self.nlive)]
        finally:
            self._unlock()

    def _reg_handles(self):
        """Every frame's ``Coordsys``, in registration order."""
        self._lock()
        try:
            return [cs for cs in self.handles if cs is not None]
        finally:
            self._unlock()

    def _reg_unconnected_on_path(self, target, source):
        """The first unconnected frame whose edge to its parent the path
        from ``source`` to ``target`` uses, or None (``KeyError`` for an
        unknown name).  Returns also the handles of both ends."""
        cdef Py_ssize_t a, b, s
        self._lock()
        try:
            a = self._slot(source, "frame")
            b = self._slot(target, "frame")
            self._sync()
            up_a = []
            s = a
            while s >= 0:
                up_a.append(s)
                s = self.slots[s].parent
            on_a = set(up_a)
            up_b = []
            s = b
            while s >= 0 and s not in on_a:
                up_b.append(s)
                s = self.slots[s].parent
            common = s
            for s in up_a:
                if s == common:
                    break
                if self.slots[s].flags & POS_SLOT_UNCONNECTED:
                    return self.slot_names[s]
            for s in up_b:
                if self.slots[s].flags & POS_SLOT_UNCONNECTED:
                    return self.slot_names[s]
            return None
        finally:
            self._unlock()

    # -- changes (Python layer) -----------------------------------------------------------

    def _reg_setup(self, str root, Coordsys root_cs):
        """Register the root frame (slot 0); the registry must be empty."""
        self._lock()
        try:
            if self.nslots:
                raise RuntimeError("registry already set up")
            self._append(root, root_cs, -1, False)
            self.outside = root_cs.node.parent if root_cs.node is not None else None
        finally:
            self._unlock()

    def _reg_restore(self, list names, list handles, set unconnected):
        """Register unpickled frames (their nodes linked already), in
        order, after the root."""
        cdef Coordsys cs
        self._lock()
        try:
            for name, cs in zip(names, handles):
                if name in self.slot_of:
                    continue                # the root
                p = self.slot_of_node.get(cs.node.parent, -1) if cs.node is not None else -1
                self._append(name, cs, p, name in unconnected)
        finally:
            self._unlock()

    cdef Coordsys _new_handle(self, str name, int kind, const double* m, double cache_time):
        """A new node with ``m``, not yet under any parent (attached under
        the lock), its history made with ``cache_time`` when not the
        default."""
        cdef Node node = node_new(None, kind, m, name)
        cdef pos_history* h
        if cache_time != POS_HISTORY_DEFAULT_CACHE_TIME:
            h = node_history(node)
            h.cache_time = cache_time
        return coordsys_from_node(node, kind)

    cdef int _attach(self, Coordsys cs, Py_ssize_t p) except -1:
        """Attach the new node of ``cs`` under slot ``p``'s node (or, for
        ``p`` -1, under the node of the root's parent)."""
        cdef Node up
        up = (<Coordsys>self.handles[p]).node if p >= 0 else self.outside
        self._own_attach(cs.node, up)
        return 0

    cdef void _own_attach(self, Node node, Node up) noexcept:
        """``node_attach``, keeping ``seen_reparents`` current when the
        registry was in step before (so this move is not taken for one made
        behind its back)."""
        cdef uint64_t before = node_reparents()
        node_attach(node, up)
        if self.seen_reparents == before:
            self.seen_reparents = node_reparents()

    def _reg_add(self, str name, str parent, object tf, double cache_time):
        """``Frames.add``: a new frame, or the connection of an unconnected
        one.  Returns its ``Coordsys``."""
        cdef Traits tr = traits_of_kind(self._kind())
        cdef double m[16]
        if tf is None:
            tf_identity(m)
        else:
            tr.tf_to_c(tf, m, "tf")
        cdef Coordsys cs = None
        cdef Py_ssize_t p, s
        if name not in self.slot_of:        # a hint, checked again under the lock
            cs = self._new_handle(name, tr.kind, m, cache_time)
        while True:
            self._lock()
            try:
                p = self._slot(parent, "parent frame")
                s = self.slot_of.get(name, -1)
                if s >= 0:
                    if not self.slots[s].flags & POS_SLOT_UNCONNECTED:
                        raise ValueError(f"frame {name!r} already exists")
                    self._move(s, p, m, NULL)
                    return self.handles[s]
                if cs is not None:
                    self._attach(cs, p)
                    self._append(name, cs, p, False)
                    return cs
            finally:
                self._unlock()
            cs = self._new_handle(name, tr.kind, m, cache_time)   # allocated unlocked

    def _reg_set(self, str child, str parent, object tf, object stamp, double cache_time,
                 bint may_move_root, tuple series=None):
        """``Frames.set``: create, re-parent and move ``child`` in one step
        (an unknown ``parent`` is created unconnected).  Returns its
        ``Coordsys``.  With ``series`` (``(stamps, tfs)``, checked by the
        caller; ``tf`` one of them, ``stamp`` None) it is
        ``Frames.set_series``: the frame is created with ``tf`` or
        re-parented (its history cleared), or left where it is, then the
        series is recorded (``Coordsys.set_tf_series``), in the same step."""
        cdef Traits tr = traits_of_kind(self._kind())
        cdef double m[16]
        cdef double ident[16]
        tr.tf_to_c(tf, m, "tf")
        tf_identity(ident)
        cdef double t = 0.0
        if stamp is not None:
            t = as_stamp(stamp, "stamp")
        cdef Coordsys new_child = None, new_parent = None, cs
        cdef Py_ssize_t p, s
        cdef bint need_child, need_parent
        cdef pos_history* h
        cdef int rc, where = 0
        if child not in self.slot_of:       # hints, checked again under the lock
            new_child = self._new_handle(child, tr.kind, m, cache_time)
            if parent not in self.slot_of:
                new_parent = self._new_handle(parent, tr.kind, ident, cache_time)
        while True:
            self._lock()
            try:
                s = self.slot_of.get(child, -1)
                p = self.slot_of.get(parent, -1)
                if s == 0 and not may_move_root:
                    raise ValueError(f"the root frame {child!r} has no parent to set")
                need_parent = p < 0 and new_parent is None
                need_child = s < 0 and new_child is None
                if not (need_parent or need_child):
                    if p < 0:           # a new parent cannot close a cycle
                        # Unconnected parents hang from the registry's own
                        # parent: the world for a Frames, the model's parent.
                        self._attach(new_parent, 0 if self.slots[0].node == NULL else -1)
                        p = self._append(parent, new_parent,
                                         0 if self.slots[0].node == NULL else -1, True)
                    if s >= 0:
                        if series is None or self._moves(s, p):
                            self._move(s, p, m, NULL if stamp is None else &t)
                        else:
                            self.slots[s].flags &= ~POS_SLOT_UNCONNECTED
                        cs = self.handles[s]
                    else:
                        if stamp is not None:
                            h = node_history(new_child.node)
                            rc = pos_history_insert(h, t, m, tr.kind, &where)
                            if rc != POS_OK:
                                raise_status(rc, 0, "set")
                        self._attach(new_child, p)
                        self._append(child, new_child, p, False)
                        cs = new_child
                    if series is not None:
                        # Checked already: C work on float64 arrays, no
                        # Python code of anybody else's.
                        cs.set_tf_series(series[0], series[1])
                    return cs
            finally:
                self._unlock()
            # What the step needs, allocated outside the lock; then again.
            if need_parent:
                new_parent = self._new_handle(parent, tr.kind, ident, cache_time)
            if need_child:
                new_child = self._new_handle(child, tr.kind, m, cache_time)

    cdef bint _moves(self, Py_ssize_t s, Py_ssize_t p) noexcept:
        """True when slot ``s`` is not under slot ``p`` yet."""
        return self.slots[s].parent != p or self.slots[s].node.parent != self.slots[p].node

    cdef int _check_no_cycle(self, Py_ssize_t s, Py_ssize_t p) except -1:
        """``ValueError`` if slot ``p``'s node is slot ``s``'s node or below it."""
        cdef const pos_node* n = self.slots[p].node
        cdef const pos_node* me = self.slots[s].node
        while n != NULL:
            if n == me:
                raise ValueError(
                    f"frame {self.slot_names[p]!r} is {self.slot_names[s]!r} or below it: "
                    f"the change would make a cycle")
            n = n.parent
        return 0

    cdef int _move(self, Py_ssize_t s, Py_ssize_t p, const double* m,
                   const double* stamp) except -1:
        """Slot ``s`` under slot ``p`` with ``m`` (a sample at ``*stamp``
        when given), connected; a frame re-parented loses its history (its
        samples were relative to the old parent).  Under the lock, after the
        cycle check; one step for every reader."""
        cdef Coordsys cs = self.handles[s]
        cdef Node up = (<Coordsys>self.handles[p]).node
        cdef pos_slot* sl = &self.slots[s]
        cdef pos_history* h = NULL
        cdef int where = 1, rc
        self._check_no_cycle(s, p)
        if stamp != NULL:
            h = node_history(cs.node)       # allocated before anything changes
        if sl.parent != p or cs.node.parent is not up:
            self._own_attach(cs.node, up)
            if cs.node.c.history != NULL:
                pos_history_clear(cs.node.c.history)
            self._unlink(s)
            self._link(s, p)
            sl.up = sl.node.parent
            self.version += 1
        if stamp != NULL:
            rc = pos_history_insert(h, stamp[0], m, cs.node.c.kind, &where)
            if rc != POS_OK:
                raise_status(rc, 0, "set")
        if where == 1:
            tf_copy(cs.node.c.local, m)
            node_touch(&cs.node.c)
        sl.flags &= ~POS_SLOT_UNCONNECTED
        return 0

    def _reg_remove(self, name):
        """``Frames.remove``: the frame must have no children."""
        cdef Py_ssize_t s
        self._lock()
        try:
            s = self._slot(name, "frame")
            if s == 0:
                raise ValueError(f"cannot remove the root frame {name!r}")
            self._sync()
            if self.slots[s].first_kid >= 0:
                raise ValueError(f"frame {name!r} has children: "
                                 f"{self._kid_names(s)}")
            if self.slots[s].jrow >= 0:
                raise ValueError(f"{name!r} is moved by a joint of the model: it cannot be "
                                 f"removed")
            self._unlink(s)
            self.slots[s].flags = 0
            self.slots[s].node = NULL
            del self.slot_of[name]
            del self.slot_of_node[(<Coordsys>self.handles[s]).node]
            self.handles[s] = None
            self.slot_names[s] = None
            self.nlive -= 1
            self.version += 1
            if self.nslots - self.nlive > max(16, self.nlive):
                self._compact()
        finally:
            self._unlock()

    cdef list _kid_names(self, Py_ssize_t s):
        cdef list out = []
        cdef Py_ssize_t c = self.slots[s].first_kid
        while c >= 0 and len(out) < 10:
            out.append(self.slot_names[c])
            c = self.slots[c].next_kid
        return out

    cdef int _kind(self) except -1:
        return (<Coordsys>self.handles[0])._kind if self.handles else 0

    # -- poses ------------------------------------------------------------------------------

    cdef int _pass(self, double* out, const unsigned char* need, const double* stamp,
                   long hop_limit, long* hops) noexcept:
        """Under the lock and the GIL, in C only, one pass in plan order:
        ``out[k]`` = the world pose of position k (a locked frame's cache, a
        root's walk to the world, else its parent's pose @ its local
        transform, at ``*stamp`` when given), for the positions ``need``
        marks (NULL: all).  Each node is read once, where it lies: no copy
        first, no second pass.  ``hops`` (NULL: no limit) counts each
        position's hops, against ``hop_limit``.  Returns _DONE, _STALE,
        _NO_DATA or a status (``out`` partly written then)."""
        cdef Py_ssize_t n = self.nlive, k, pp
        cdef pos_node* nd
        cdef double* o
        cdef double m[16]
        cdef const double* local
        cdef long h
        cdef int rc
        for k in range(n):
            if k + _AHEAD < n:
                nd = self.plan[k + _AHEAD].node
                if nd != NULL:
                    POS_PREFETCH_NODE(nd)
            if need != NULL and not need[k]:
                continue
            nd = self.plan[k].node
            o = out + 16 * k
            if nd == NULL:
                tf_identity(o)
                if hops != NULL:
                    hops[k] = 0
                continue
            if nd.parent != self.plan[k].up:
                return _STALE
            pp = self.plan[k].ppos
            if stamp == NULL and nd.locked:
                tf_copy(o, nd.cache)
                h = 0
            elif pp < 0 and nd.parent != NULL:      # walked in full, to the world
                rc = node_walk(nd, hop_limit, o) if stamp == NULL else \
                    _walk_at(nd, stamp[0], hop_limit, o)
                if rc == POS_ERR_EXTRAPOLATION:
                    return _NO_DATA
                if rc != POS_OK:
                    return rc
                h = 0 if hops == NULL else (
                    _present_hops(nd) if stamp == NULL else _all_hops(nd))
            else:
                if stamp == NULL:
                    local = nd.local
                elif node_tf_at(nd, stamp[0], m) == POS_OK:
                    local = m
                else:
                    return _NO_DATA
                if pp >= 0:
                    tf_compose(o, out + 16 * pp, local)
                else:
                    tf_copy(o, local)
                h = 1 + (hops[pp] if pp >= 0 and hops != NULL else 0)
            if hops != NULL:
                # Only a selected frame's own walk counts against the limit
                # (need 2; ancestors computed on its way are need 1).
                if h > hop_limit and (need == NULL or need[k] == 2):
                    return POS_ERR_HOP_LIMIT
                hops[k] = h
        return _DONE

    cdef int _need(self, list names, unsigned char* need, Py_ssize_t* sel,
                   bint present) except -1:
        """Under the lock: ``sel`` = the positions of ``names``; ``need``
        marks them 2 and the ancestors their poses start from 1 (up to a
        locked frame, whose cache ends a present walk)."""
        cdef Py_ssize_t i, k
        cdef pos_node* nd
        memset(need, 0, self.nlive)
        for i in range(len(names)):
            k = self.pos_of[self._slot(names[i], "frame")]
            sel[i] = k
            need[k] = 2
        for i in range(len(names)):
            k = sel[i]
            while True:
                nd = self.plan[k].node
                if present and nd != NULL and nd.locked:
                    break
                k = self.plan[k].ppos
                if k < 0 or need[k]:
                    break
                need[k] = 1
        return 0

    cdef int _run(self, double* out, Py_ssize_t n, list names, Py_ssize_t* sel,
                  const double* stamp, long hop_limit) except -2:
        """The poses of the registry into ``out`` (``n * 16`` doubles: the
        registry must have ``n`` frames, else _RESIZED), at ``*stamp`` (NULL:
        the present), in one step for every other call on the registry: one
        pass under the lock (``_pass``).  With ``names``, ``sel`` receives
        their positions and only they and their ancestors are computed.  A
        frame without data at the stamp raises the ``ExtrapolationError`` of
        its own walk (which names it)."""
        cdef long* hops = NULL
        cdef unsigned char* need = NULL
        cdef int rc = _DONE
        try:
            if hop_limit < POS_NO_HOP_LIMIT:
                hops = <long*>PyMem_Malloc(max(n, 1) * sizeof(long))
                if hops == NULL:
                    raise MemoryError()
            if names is not None:
                need = <unsigned char*>PyMem_Malloc(max(n, 1))
                if need == NULL:
                    raise MemoryError()
            self._lock()
            try:
                if self.nlive != n:
                    return _RESIZED
                pos_zeroupper()
                while True:
                    self._sync()
                    self._ensure_plan()
                    if names is not None:
                        self._need(names, need, sel, stamp == NULL)
                    rc = self._pass(out, need, stamp, hop_limit, hops)
                    if rc != _STALE:
                        break
                    self._rescan()
                if rc == _NO_DATA:
                    self._raise_no_data(need, stamp[0], hop_limit)
                if rc != _DONE:
                    raise_status(rc, hop_limit, "poses")
            finally:
                self._unlock()
        finally:
            PyMem_Free(hops)
            PyMem_Free(need)
        return _DONE

    cdef int _raise_no_data(self, const unsigned char* need, double t, long hop_limit) except -1:
        """The walk of each needed frame at ``t``, in order, until one raises
        the ``ExtrapolationError`` that names the frame without data."""
        cdef double m[16]
        cdef Py_ssize_t k
        cdef Coordsys cs
        wcs = coordsys_from_node(None, self._kind())
        for k in range(self.nlive):
            if need == NULL or need[k]:
                cs = self.handles[self.plan[k].slot]
                coordsys_map_at(cs, wcs, hop_limit, t, "poses", m)
        raise RuntimeError("poses: a frame lacked data, but its walk found it")

    def _reg_poses(self, names, object stamp, long hop_limit):
        """``(poses, positions)``: the world poses ``(n, 4, 4)`` of every
        position (only the selected ones and their ancestors are written when
        ``names`` is given, whose positions are the second item, else None),
        at ``stamp`` (a float; None: the present)."""
        cdef double t = 0.0
        if stamp is not None:
            t = stamp
        cdef list sel_names = None if names is None else list(names)
        cdef cnp.ndarray sel = None
        cdef cnp.ndarray buf
        cdef Py_ssize_t n
        if sel_names is not None:
            sel = np.empty(len(sel_names), dtype=np.intp)
        while True:
            n = self.nlive
            buf = np.empty((n, 4, 4))
            if self._run(_f64(buf), n, sel_names,
                         <Py_ssize_t*>cnp.PyArray_DATA(sel) if sel is not None else NULL,
                         NULL if stamp is None else &t, hop_limit) == _DONE:
                return buf, sel

    def _reg_poses_into(self, cnp.ndarray out):
        """The present poses of every frame into ``out`` (C-contiguous
        float64 of ``16 * n`` values, checked by the caller); False when the
        registry no longer has ``out.size // 16`` frames."""
        return self._run(_f64(out), out.size // 16, None, NULL, NULL,
                         POS_NO_HOP_LIMIT) == _DONE

    def _reg_fresh_poses(self):
        """A new ``(n, 4, 4)`` array of every present pose (``poses()``)."""
        cdef cnp.npy_intp dims[3]
        cdef cnp.ndarray out
        dims[1] = 4
        dims[2] = 4
        while True:
            dims[0] = self.nlive
            out = cnp.PyArray_EMPTY(3, dims, cnp.NPY_FLOAT64, 0)
            if self._run(_f64(out), dims[0], None, NULL, NULL, POS_NO_HOP_LIMIT) == _DONE:
                return out

    def _reg_latest_poses(self, names, long hop_limit):
        """Each frame's own walk at ``"latest"`` (its path's newest common
        time), in iteration order or for ``names``, in one step."""
        cdef list sel_names = None if names is None else list(names)
        cdef Py_ssize_t n, k
        cdef cnp.ndarray out
        cdef Coordsys cs
        cdef double* o
        while True:
            n = self.nlive if sel_names is None else len(sel_names)
            out = np.empty((n, 4, 4))
            o = _f64(out)
            self._lock()
            try:
                if sel_names is None and self.nlive != n:
                    continue
                self._sync()
                self._ensure_plan()
                wcs = coordsys_from_node(None, self._kind())
                for k in range(n):
                    cs = self.handles[self.plan[k].slot if sel_names is None
                                      else self._slot(sel_names[k], "frame")]
                    if coordsys_map_at(cs, wcs, hop_limit, "latest", "poses", o + 16 * k) is None:
                        pass        # a path without samples: its present walk
                return out
            finally:
                self._unlock()

    # -- joints ------------------------------------------------------------------------------

    def _reg_set_joints(self, list child_names, jtype, origin, axis, qi, vi, mult, offset,
                        actuated, Py_ssize_t nq, Py_ssize_t nv):
        """The joint rows of a model (once, at construction): row j moves the
        frame ``child_names[j]`` by ``value_j = mult[j] * q[qi[j]] + offset[j]``
        (revolute, prismatic), or by the values ``q[qi[j] .. qi[j] + n]`` of
        a free (n = 7), planar (3) or ball (4) joint, which are actuated and
        mimicked by none; its velocity coordinates (Jacobian columns) start
        at ``vi[j]`` (a mimic: its driver's), ``nv`` in all.  The present q
        starts at zero, with identity quaternions."""
        cdef Py_ssize_t nj = len(child_names), j, s, i, w
        # Typed views: element reads in C (indexing the arrays as objects
        # cost more than the rest of a small model's load_urdf).
        cdef const int[::1] jt = np.ascontiguousarray(jtype, dtype=np.intc).reshape(nj)
        cdef const double[:, ::1] org = np.ascontiguousarray(origin,
                                                             dtype=np.float64).reshape(nj, 16)
        cdef const double[:, ::1] ax = np.ascontiguousarray(axis, dtype=np.float64).reshape(nj, 3)
        cdef const Py_ssize_t[::1] qix = np.ascontiguousarray(qi, dtype=np.intp).reshape(nj)
        cdef const Py_ssize_t[::1] vix = np.ascontiguousarray(vi, dtype=np.intp).reshape(nj)
        cdef const double[::1] mu = np.ascontiguousarray(mult, dtype=np.float64).reshape(nj)
        cdef const double[::1] of = np.ascontiguousarray(offset, dtype=np.float64).reshape(nj)
        cdef const int[::1] act = np.ascontiguousarray(actuated, dtype=np.intc).reshape(nj)
        for j in range(nj):
            w = _joint_nqv(jt[j])
            if w < 0 or not 0 <= qix[j] <= nq - w or not 0 <= vix[j] <= nv - _joint_nvv(jt[j]) \
                    or (w > 1 and not (act[j] and mu[j] == 1.0 and of[j] == 0.0)):
                raise ValueError("bad joint table row")
        cdef pos_joint* rows = <pos_joint*>PyMem_Malloc(max(nj, 1) * sizeof(pos_joint))
        cdef double* q = <double*>PyMem_Malloc(max(nq, 1) * sizeof(double))
        if rows == NULL or q == NULL:
            PyMem_Free(rows)
            PyMem_Free(q)
            raise MemoryError()
        memset(q, 0, max(nq, 1) * sizeof(double))
        self._lock()
        try:
            for j in range(nj):
                s = self._slot(child_names[j], "link")
                for i in range(16):
                    rows[j].origin[i] = org[j, i]
                for i in range(3):
                    rows[j].axis[i] = ax[j, i]
                rows[j].mult = mu[j]
                rows[j].offset = of[j]
                rows[j].qi = qix[j]
                rows[j].nqv = _joint_nqv(jt[j])
                rows[j].vi = vix[j]
                rows[j].nvv = _joint_nvv(jt[j])
                rows[j].slot = s
                rows[j].type = jt[j]
                rows[j].actuated = act[j]
                if rows[j].type == POS_JOINT_FREE or rows[j].type == POS_JOINT_BALL:
                    q[rows[j].qi + rows[j].nqv - 1] = 1.0      # qw of the identity
                self.slots[s].jrow = j
            PyMem_Free(self.joints)
            PyMem_Free(self.q)
            self.joints = rows
            self.q = q
            self.nj = nj
            self.nq = nq
            self.nv = nv
        except BaseException:
            PyMem_Free(rows)
            PyMem_Free(q)
            raise
        finally:
            self._unlock()

    cdef Py_ssize_t _locals(self, const double* q, const unsigned char* rows,
                            double* out) noexcept nogil:
        """``out[j]`` = the local transform of joint row j for ``q``, for
        the rows ``rows`` marks (NULL: all); the first row whose values give
        no motion (``_joint_local``) or whose transform is not finite, or
        -1."""
        cdef Py_ssize_t j
        for j in range(self.nj):
            if rows != NULL and not rows[j]:
                continue
            if not _joint_local(out + 16 * j, &self.joints[j], q) or \
                    not _finite16(out + 16 * j):
                return j
        return -1

    cdef int set_q_c(self, const double* q, Py_ssize_t nq) except -1:
        """The present joint values (``nq`` finite doubles): every moving
        link's local transform, in one step; ``-1`` with ``ValueError`` when
        a joint transform would not be finite (nothing changes)."""
        return self._apply(q, NULL, NULL)

    cdef int _apply(self, const double* q, const unsigned char* rows,
                    const double* stamp) except -1:
        """``q`` into the rows ``rows`` marks (NULL: all), as the present or
        as samples at ``*stamp`` (the present follows a link only where the
        sample is its newest, and ``q`` only where its own joint's link
        followed).  Validated first: a transform that would not be finite
        raises ``ValueError`` naming the joint, and nothing changes."""
        cdef double small[16 * _SMALL_JOINTS]
        cdef double* loc = small
        cdef Py_ssize_t j, bad
        cdef pos_joint* r
        cdef pos_node* nd
        cdef int where = 1, rc
        if self.nj > _SMALL_JOINTS:
            loc = <double*>PyMem_Malloc(self.nj * 16 * sizeof(double))
            if loc == NULL:
                raise MemoryError()
        try:
            pos_zeroupper()
            bad = self._locals(q, rows, loc)
            if bad >= 0:
                self._refuse_row(bad, "")
            self._lock()
            try:
                if stamp != NULL:
                    for j in range(self.nj):         # allocated before any change
                        if rows == NULL or rows[j]:
                            node_history((<Coordsys>self.handles[self.joints[j].slot]).node)
                for j in range(self.nj):
                    if rows != NULL and not rows[j]:
                        continue
                    r = &self.joints[j]
                    nd = self.slots[r.slot].node
                    if stamp != NULL:
                        rc = pos_history_insert(nd.history, stamp[0], loc + 16 * j, nd.kind,
                                                &where)
                        if rc != POS_OK:
                            raise_status(rc, 0, "set_q")
                    if where == 1:
                        tf_copy(nd.local, loc + 16 * j)
                        node_touch(nd)
                        if r.actuated:
                            _own_q(self.q, r, q)
            finally:
                self._unlock()
        finally:
            if loc != small:
                PyMem_Free(loc)
        return 0

    cdef int _refuse_row(self, Py_ssize_t bad, str where) except -1:
        """``ValueError`` for joint row ``bad``, whose values give no motion
        (``_joint_local``) or a transform that is not finite."""
        cdef pos_joint* r = &self.joints[bad]
        cdef str link = repr(self.slot_names[r.slot])
        if r.type == POS_JOINT_FREE or r.type == POS_JOINT_BALL:
            k = r.qi + (3 if r.type == POS_JOINT_FREE else 0)
            raise ValueError(f"{where}the quaternion q[{k}:{k + 4}] of the joint moving link "
                             f"{link} is zero: it gives no rotation")
        if r.nqv > 1:
            raise ValueError(f"{where}joint values q[{r.qi}:{r.qi + r.nqv}] give a transform "
                             f"that is not finite at link {link}")
        raise ValueError(f"{where}joint values give a transform that is not finite at link "
                         f"{link} (value {r.mult!r} * q[{r.qi}] + {r.offset!r})")

    def _reg_set_q(self, cnp.ndarray q, object stamp, cnp.ndarray rows):
        """``q`` (float64 C-contiguous ``(nq,)``, finite: checked by the
        caller) into the rows ``rows`` marks (uint8 ``(nj,)``; None: all), at
        ``stamp`` (None: the present)."""
        cdef double t = 0.0
        if stamp is not None:
            t = as_stamp(stamp, "stamp")
        self._apply(_f64(q), NULL if rows is None else <unsigned char*>cnp.PyArray_DATA(rows),
                    NULL if stamp is None else &t)

    def _reg_set_q_fast(self, object q):
        """Fast path of ``set_q(q)``: when ``q`` is a C-contiguous float64
        ndarray of ``nq`` finite values, apply it and return True; False
        (nothing changed) for anything else, which the caller converts."""
        if type(q) is not cnp.ndarray:
            return False
        cdef cnp.ndarray a = <cnp.ndarray>q
        if (cnp.PyArray_TYPE(a) != cnp.NPY_FLOAT64 or cnp.PyArray_NDIM(a) != 1
                or cnp.PyArray_DIMS(a)[0] != self.nq or not cnp.PyArray_ISCARRAY_RO(a)):
            return False
        cdef double* src = _f64(a)
        cdef Py_ssize_t i
        for i in range(self.nq):
            if not isfinite(src[i]):
                return False
        self._apply(src, NULL, NULL)
        return True

    def _reg_q(self):
        """A copy of the present joint values."""
        cdef cnp.ndarray out = np.empty(self.nq)
        self._lock()
        try:
            if self.nq:
                memcpy(_f64(out), self.q, self.nq * sizeof(double))
        finally:
            self._unlock()
        return out

    def _reg_restore_q(self, cnp.ndarray q):
        """Set the present joint values without touching the links (an
        unpickled model, whose links come with their own transforms)."""
        cdef Py_ssize_t i
        self._lock()
        try:
            for i in range(min(self.nq, q.shape[0])):
                self.q[i] = q[i]
        finally:
            self._unlock()

    def _reg_poses_q(self, cnp.ndarray Q, names, cnp.ndarray into=None):
        """``(poses, None)``: world poses ``(B, n, 4, 4)`` of every
        position for each row of ``Q`` (``(B, nq)`` float64 C-contiguous,
        finite: checked by the caller), or with ``names`` ``(B, len(names),
        4, 4)`` of those frames only, locks ignored and the nodes
        untouched (None: no positions to select from).  Frames not moved by
        a joint contribute their present local transforms, and a root of the
        pass the product of its ancestors' local transforms.  ``into``: a
        writeable C-contiguous float64 array (checked by the caller) that
        the poses are written into when it has their shape (a fresh array
        otherwise: the registry changed size meanwhile), sparing a large
        batch a new array's first touch and a copy; a batch that will be
        refused (``_rows_refused``) leaves it unwritten."""
        cdef Py_ssize_t B = Q.shape[0], nq = self.nq, nj = self.nj
        cdef list sel_names = None if names is None else list(names)
        cdef cnp.ndarray sel = None
        if sel_names is not None:
            sel = np.empty(len(sel_names), dtype=np.intp)
        cdef Py_ssize_t n, k, s, b, b1, bad
        cdef cnp.ndarray out
        cdef double* base = NULL
        cdef double* pre = NULL
        cdef Py_ssize_t* ppos = NULL
        cdef Py_ssize_t* jrow = NULL
        cdef pos_joint* rows = NULL
        cdef pos_node* nd
        cdef const pos_node* a
        cdef unsigned char* need = NULL
        cdef double* po
        cdef const double* pq
        cdef double* fix = NULL
        cdef double* lanes = NULL
        cdef int simd = pos_simd_level()
        cdef bint four = POS_POSES4 and simd >= 1 and B >= 4
        cdef _pick pick
        cdef _pick* pk = NULL
        while True:
            n = self.nlive
            if into is not None and into.shape[0] == B and into.shape[1] == n:
                out = into
            else:
                out = np.empty((B, n if sel is None else sel.shape[0], 4, 4))
            base = <double*>PyMem_Malloc(max(n, 1) * 16 * sizeof(double))
            pre = <double*>PyMem_Malloc(max(n, 1) * 16 * sizeof(double))
            ppos = <Py_ssize_t*>PyMem_Malloc(max(n, 1) * sizeof(Py_ssize_t))
            jrow = <Py_ssize_t*>PyMem_Malloc(max(n, 1) * sizeof(Py_ssize_t))
            rows = <pos_joint*>PyMem_Malloc(max(nj, 1) * sizeof(pos_joint))
            need = <unsigned char*>PyMem_Malloc(max(n, 1))
            pick.tmp = NULL
            if sel is not None:
                pick.tmp = <double*>PyMem_Malloc(max(n, 1) * 16 * sizeof(double))
                pick.sel = <Py_ssize_t*>cnp.PyArray_DATA(sel)
                pick.nsel = sel.shape[0]
                pick.need = need
                pk = &pick
            if four:
                fix = <double*>PyMem_Malloc(max(n, 1) * 16 * sizeof(double))
                lanes = <double*>PyMem_Malloc((60 * max(nj, 1) + 48 * (n + 2)) * sizeof(double))
            try:
                if not (base and pre and ppos and jrow and rows and need):
                    raise MemoryError()
                if (four and not (fix and lanes)) or (pk != NULL and pick.tmp == NULL):
                    raise MemoryError()
                # Copied under the lock: each position's local transform (rows
                # of moving joints are recomputed per configuration), and for
                # a root of the pass the world pose of its parent, locks
                # ignored.
                self._lock()
                try:
                    if self.nlive != n:
                        continue
                    self._sync()
                    self._ensure_plan()
                    if sel_names is not None:
                        self._need(sel_names, need, <Py_ssize_t*>cnp.PyArray_DATA(sel), False)
                    memcpy(rows, self.joints, nj * sizeof(pos_joint))
                    for k in range(n):
                        s = self.plan[k].slot
                        nd = self.slots[s].node
                        ppos[k] = self.plan[k].ppos
                        jrow[k] = self.slots[s].jrow
                        tf_identity(pre + 16 * k)
                        if nd == NULL:
                            tf_identity(base + 16 * k)
                            continue
                        tf_copy(base + 16 * k, nd.local)
                        if ppos[k] < 0:
                            a = nd.parent
                            while a != NULL:
                                tf_compose(pre + 16 * k, a.local, pre + 16 * k)
                                a = a.parent
                finally:
                    self._unlock()
                if out is into and _rows_refused(_f64(Q), B, nq, nj, rows) >= 0:
                    # A configuration will be refused: computed in a fresh
                    # array (which names it below), ``into`` left as it was.
                    out = np.empty((B, n, 4, 4))
                if four:
                    _poses_fix(fix, n, base, pre, ppos, jrow)
                b = 0
                po = _f64(out)
                pq = _f64(Q)
                while b < B:
                    b1 = min(B, b + _CHUNK)
                    with nogil:
                        if four:
                            bad = _poses_q4(po, pq, b, b1, n, nq, nj, base, pre, ppos, jrow,
                                            rows, fix, lanes, simd, pk)
                        else:
                            bad = _poses_q(po, pq, b, b1, n, nq, base, pre, ppos, jrow, rows,
                                           pk)
                    if bad >= 0:
                        self._refuse_row(jrow[bad % n], f"poses: configuration {bad // n}: ")
                    b = b1
                    if b < B:
                        PyErr_CheckSignals()    # Ctrl-C between chunks
                return out, None
            finally:
                PyMem_Free(base)
                PyMem_Free(pre)
                PyMem_Free(ppos)
                PyMem_Free(jrow)
                PyMem_Free(rows)
                PyMem_Free(need)
                PyMem_Free(fix)
                PyMem_Free(lanes)
                PyMem_Free(pick.tmp)
                fix = NULL
                lanes = NULL
                pick.tmp = NULL

    # -- motion: Jacobians ------------------------------------------------------------------

    cdef Py_ssize_t _jac_copy(self, Py_ssize_t k, Py_ssize_t m, Py_ssize_t* path, double* F,
                              pos_joint* rows) except -1:
        """Under the lock: what the Jacobian of position ``k`` reads, copied.
        The path from the root of the pass down to ``k`` (``m`` positions,
        ``_jac_depth``; ``path`` room for them) is folded into its moving
        joints: ``rows[i]`` the i-th joint row on the path (root first),
        whose origin then holds ``F[i] @ origin``, with ``F[i]`` (16 doubles
        each) the product of the fixed local transforms before the joint
        (``F[0]`` starting from the world, as poses(Q): locks ignored);
        ``F[nk]`` is the product of those after the last joint (of all of
        them when ``nk`` is 0).  Returns ``nk``, the joints on the path;
        ``F`` holds ``m + 1`` and ``rows`` ``m`` entries."""
        cdef Py_ssize_t nk = 0, i, kk = k, j
        cdef const pos_node* a
        cdef pos_node* nd
        # F[nk] is still the identity (nothing composed into it): the first
        # transform is copied, and a joint right after a joint keeps its origin.
        cdef bint unit = True
        for i in range(m - 1, -1, -1):
            path[i] = kk
            kk = self.plan[kk].ppos
        tf_identity(F)
        nd = self.plan[path[0]].node
        if nd != NULL:                  # the root of the pass: its ancestors
            a = nd.parent
            while a != NULL:
                if unit:
                    tf_copy(F, a.local)
                    unit = False
                else:
                    tf_compose(F, a.local, F)
                a = a.parent
        for i in range(m):
            kk = path[i]
            nd = self.plan[kk].node
            j = self.slots[self.plan[kk].slot].jrow
            if j >= 0:
                rows[nk] = self.joints[j]
                if not unit:
                    tf_compose(rows[nk].origin, F + 16 * nk, rows[nk].origin)
                nk += 1
                tf_identity(F + 16 * nk)
                unit = True
            elif nd != NULL:
                if unit:
                    tf_copy(F + 16 * nk, nd.local)
                    unit = False
                else:
                    tf_compose(F + 16 * nk, F + 16 * nk, nd.local)
        return nk

    cdef Py_ssize_t _jac_depth(self, Py_ssize_t k) noexcept:
        """Positions from ``k`` up to the root of its pass (under the lock)."""
        cdef Py_ssize_t m = 0
        while k >= 0:
            m += 1
            k = self.plan[k].ppos
        return m

    cdef int jacobian_c(self, object name, Py_ssize_t k, const double* Q, Py_ssize_t B,
                        int frame, double* out) except -1:
        """The Jacobians ``(B, 6, nv)`` of the frame ``name`` (or, for a None
        ``name``, of position ``k`` in iteration order) for the ``B`` rows of
        ``Q`` (``B * nq`` finite doubles; NULL: the present ``q``, ``B`` 1)
        into ``out``, in ``frame`` (JAC_WORLD, JAC_LOCAL, JAC_ALIGNED).  The
        path is copied under the lock; the columns are computed after it,
        without the GIL for many configurations, answering Ctrl-C between
        chunks of them."""
        cdef Py_ssize_t nq = self.nq, nv = self.nv
        cdef Py_ssize_t m, nk = 0, b, b1, bad
        # Configurations computed together (_jacobians).
        cdef Py_ssize_t bs = max(1, min(B, _SC_BLOCK))
        # A path of up to _JAC_SMALL positions and q of up to _SMALL_JOINTS
        # values live on the stack (a control loop's call allocates nothing).
        cdef double F_s[16 * (_JAC_SMALL + 1)]
        cdef double work_s[16 * _JAC_SMALL]
        cdef double sc_s[3 * (_JAC_SMALL + 3)]
        cdef pos_joint rows_s[_JAC_SMALL]
        cdef Py_ssize_t path_s[_JAC_SMALL]
        cdef double q_s[_SMALL_JOINTS]
        cdef double* F = F_s
        cdef double* work = work_s
        cdef pos_joint* rows = rows_s
        cdef Py_ssize_t* path = path_s
        cdef double* q0 = q_s
        cdef double* sc = sc_s
        cdef double* w4 = NULL
        cdef int simd = pos_simd_level()
        if frame != JAC_WORLD and frame != JAC_LOCAL and frame != JAC_ALIGNED:
            raise ValueError(f"jacobian: bad frame code {frame}")
        try:
            self._lock()
            try:
                self._sync()
                self._ensure_plan()
                if name is not None:
                    k = self.pos_of[self._slot(name, "frame")]
                elif not 0 <= k < self.nlive:
                    raise IndexError(f"jacobian: frame index {k} out of range "
                                     f"[0, {self.nlive})")
                # C buffers (no Python object): their size is known only here.
                m = self._jac_depth(k)
                if m > _JAC_SMALL:
                    F = <double*>PyMem_Malloc((m + 1) * 16 * sizeof(double))
                    rows = <pos_joint*>PyMem_Malloc(m * sizeof(pos_joint))
                    path = <Py_ssize_t*>PyMem_Malloc(m * sizeof(Py_ssize_t))
                if m > _JAC_SMALL or bs > 1:
                    work = <double*>PyMem_Malloc(bs * m * 16 * sizeof(double))
                    sc = <double*>PyMem_Malloc((bs * m + 3) * 3 * sizeof(double))
                if nq > _SMALL_JOINTS:
                    q0 = <double*>PyMem_Malloc(nq * sizeof(double))
                if F == NULL or work == NULL or rows == NULL or path == NULL or q0 == NULL \
                        or sc == NULL:
                    raise MemoryError()
                if Q == NULL and nq:
                    memcpy(q0, self.q, nq * sizeof(double))
                nk = self._jac_copy(k, m, path, F, rows)
            finally:
                self._unlock()
            if Q == NULL:
                Q = q0
                B = 1
            # Checked before anything is written: a rejected call leaves
            # ``out`` as it was.
            if B * nk > _NOGIL_MIN:
                with nogil:
                    bad = _rows_refused(Q, B, nq, nk, rows)
            else:
                bad = _rows_refused(Q, B, nq, nk, rows)
            if bad >= 0:
                self._refuse_path_row(&rows[bad % nk], f"jacobian: configuration {bad // nk}: ")
            if POS_JAC4 and simd >= 1 and B >= 4 and _revolute_prismatic(rows, nk):
                w4 = <double*>PyMem_Malloc((48 * (nk + 1) + 24 * nv) * sizeof(double))
                if w4 == NULL:
                    raise MemoryError()
            b = 0
            while b < B:
                b1 = min(B, b + _CHUNK)
                if (b1 - b) * nk > _NOGIL_MIN:
                    with nogil:
                        _jacobians(out, Q, b, b1, nq, nv, nk, F, rows, frame, work, bs, sc,
                                   simd, w4)
                else:           # releasing the GIL costs more than so few joints
                    _jacobians(out, Q, b, b1, nq, nv, nk, F, rows, frame, work, bs, sc,
                               simd, w4)
                b = b1
                if b < B:
                    PyErr_CheckSignals()    # Ctrl-C between chunks
        finally:
            if F != F_s:
                PyMem_Free(F)
            if work != work_s:
                PyMem_Free(work)
            if rows != rows_s:
                PyMem_Free(rows)
            if path != path_s:
                PyMem_Free(path)
            if q0 != q_s:
                PyMem_Free(q0)
            if sc != sc_s:
                PyMem_Free(sc)
            PyMem_Free(w4)
        return 0

    cdef int _refuse_path_row(self, const pos_joint* r, str where) except -1:
        """``_refuse_row`` for ``r``, a copy of a joint row (found again by
        its slot; a plain ``ValueError`` if the registry changed since)."""
        if 0 <= r.slot < self.nslots and self.slots[r.slot].jrow >= 0:
            self._refuse_row(self.slots[r.slot].jrow, where)
        raise ValueError(f"{where}joint values give no motion (q[{r.qi}:{r.qi + r.nqv}])")

    def _reg_jacobian(self, name, cnp.ndarray Q, int frame, cnp.ndarray out):
        """``model.jacobian``: the Jacobians of ``name`` into ``out`` (float64
        C-contiguous ``(B, 6, nv)``), for the rows of ``Q`` (float64
        C-contiguous ``(B, nq)``, finite; None: the present q, ``B`` 1), all
        checked by the caller."""
        cdef Py_ssize_t B = 1 if Q is None else Q.shape[0]
        self.jacobian_c(name, -1, NULL if Q is None else _f64(Q), B, frame, _f64(out))
        return out

    @cython.embedsignature(False)       # it is Model.jacobian: no private name in its doc
    def _model_jacobian(self, name, q=None, *, frame="world", out=None):
        """The geometric Jacobian of the frame ``name``: ``(6, nv)``, linear
        rows first, then angular (Pinocchio's ``computeFrameJacobian``).

        Column ``k`` is the velocity of the frame per unit of velocity
        coordinate ``k`` (``model.nv`` of them: one per revolute, continuous
        or prismatic joint, at its place in ``q`` when every joint has one
        value).  For a revolute joint of world axis ``a`` through ``p``,
        ``[a x (p_ref - p); a]``, for a prismatic one ``[a; 0]``; a mimic
        joint adds ``multiplier`` times its own column to its driver's.
        Free, planar and ball joints have Pinocchio's velocity, in the
        joint's own frame after its motion (the child link's frame, axes
        ``x_j, y_j, z_j``, origin ``p``): a free joint 6 columns ``[v; w]``
        (``[x_j; 0]``, ``[y_j; 0]``, ``[z_j; 0]``, then one per rotation about
        ``x_j, y_j, z_j`` through ``p``), a planar joint 3 (``vx, vy`` along
        ``x_j, y_j``, ``wz`` about ``z_j``), a ball joint 3 (rotations about
        ``x_j, y_j, z_j``).  So ``J @ v`` is the frame's velocity for the
        joint velocities ``v`` (``(nv,)``), not for ``dq/dt``: a free joint's
        ``v`` is not the derivative of its quaternion.
        Frames not below any moving joint have a zero Jacobian.

        Parameters
        ----------
        name : str
            A link, or any frame of the model (one added with ``add`` under
            a link too).
        q : array_like, optional
            ``(nq,)`` joint values, or ``(B, nq)`` for ``B`` configurations
            in one call (in C without the GIL, answering Ctrl-C between
            chunks of configurations: ``out`` may then be partly written).
            None: the present ``q``.  Either way the Jacobian is computed
            as ``poses(q)`` computes poses: locks ignored, the links moved
            by ``q`` from their joints (a link ``tf`` set by hand is not
            used), the other frames with their present local transforms;
            quaternions are normalised.
        frame : {"world", "local", "aligned"}
            The velocity ``"world"`` (Pinocchio's ``WORLD``: the spatial
            velocity, i.e. ``p_ref`` is the world origin, world axes),
            ``"local"`` (``LOCAL``: ``p_ref`` the frame's origin, rows in the
            frame's axes) or ``"aligned"`` (``LOCAL_WORLD_ALIGNED``: the
            frame's origin, world axes).  The world is the model's world
            (the root link's parent walked to the world).
        out : ndarray, optional
            C-contiguous writeable float64 array of the result's shape.

        Returns
        -------
        ndarray
            ``(6, nv)``, or ``(B, 6, nv)`` for ``(B, nq)`` values (``out``
            when given).

        Raises
        ------
        KeyError
            An unknown frame.
        TypeError
            ``q`` is not real numbers, or ``out`` is not an ndarray.
        ValueError
            A bad ``frame``, a ``q`` of the wrong shape or not finite, a
            zero quaternion (of a joint on the frame's path) or values whose
            joint transform would not be finite, or an unsuitable ``out``;
            ``out`` is then unchanged.
        """
        # The control-rate call, one call into C: q None or a C-contiguous
        # float64 (nq,) array of finite values, a known frame, no out.
        # Everything else goes through Model._jacobian_checked.
        cdef int code = -1
        cdef cnp.ndarray a
        cdef Py_ssize_t i
        cdef double* src = NULL
        cdef cnp.npy_intp dims[2]
        if out is None and type(frame) is str:
            code = _jac_frame_code(frame)
        if code >= 0 and q is not None:
            if type(q) is not cnp.ndarray:
                code = -1
            else:
                a = <cnp.ndarray>q
                if (cnp.PyArray_TYPE(a) != cnp.NPY_FLOAT64 or cnp.PyArray_NDIM(a) != 1
                        or cnp.PyArray_DIMS(a)[0] != self.nq or not cnp.PyArray_ISCARRAY_RO(a)):
                    code = -1
                else:
                    src = _f64(a)
                    for i in range(self.nq):
                        if not isfinite(src[i]):
                            code = -1
                            break
        if code < 0:
            return self._jacobian_checked(name, q, frame, out)
        dims[0] = 6
        dims[1] = self.nv
        res = cnp.PyArray_EMPTY(2, dims, cnp.NPY_FLOAT64, 0)
        self.jacobian_c(name, -1, src, 1, code, _f64(res))
        return res

    # -- the C API (ninpos.capi) ---------------------------------------------------------------

    cdef int poses_c(self, double* out, Py_ssize_t n) except -1:
        """The present poses of every frame, in iteration order, into ``out``
        (``n * 16`` doubles); ``ValueError`` when the registry does not have
        ``n`` frames."""
        if self._run(out, n, None, NULL, NULL, POS_NO_HOP_LIMIT) != _DONE:
            raise ValueError(f"poses: the registry has {self.nlive} frames, not {n}")
        return 0


cdef Py_ssize_t _poses_q(double* o, const double* Q, Py_ssize_t b0, Py_ssize_t b1,
                         Py_ssize_t n, Py_ssize_t nq, const double* base, const double* pre,
                         const Py_ssize_t* ppos, const Py_ssize_t* jrow, const pos_joint* rows,
                         const _pick* pk) noexcept nogil:
    """World poses for configurations ``b0 .. b1`` (see _reg_poses_q); -1,
    or ``b * n + k`` for the first configuration ``b`` whose joint at
    position ``k`` gives no motion (``_joint_local``).  ``pk``: NULL (every
    position, ``n`` poses a configuration), or the ``pk.nsel`` poses to
    write, each configuration computed in full into ``pk.tmp``."""
    cdef Py_ssize_t b, k, j, p
    cdef double* ob
    cdef double loc[16]
    cdef const double* lk
    cdef const double* up
    pos_zeroupper()
    for b in range(b0, b1):
        ob = o + 16 * n * b if pk == NULL else pk.tmp
        for k in range(n):
            j = jrow[k]
            if j >= 0:
                if not _joint_local(loc, &rows[j], Q + nq * b):
                    return b * n + k
                lk = loc
            else:
                lk = base + 16 * k
            p = ppos[k]
            up = pre + 16 * k
            if p >= 0:
                up = ob + 16 * p
            tf_compose(ob + 16 * k, up, lk)
        if pk != NULL:
            for k in range(pk.nsel):
                tf_copy(o + 16 * (pk.nsel * b + k), ob + 16 * pk.sel[k])
    return -1


cdef void _poses_fix(double* fix, Py_ssize_t n, const double* base, const double* pre,
                     const Py_ssize_t* ppos, const Py_ssize_t* jrow) noexcept nogil:
    """``fix`` (16 doubles a position) as ``pos_poses4`` reads it: a fixed
    position's local transform, or its whole world pose at a root of the
    pass (the product ``_poses_q`` computes for every configuration); the
    parent's pose at a root moved by a joint."""
    cdef Py_ssize_t k
    for k in range(n):
        if jrow[k] >= 0:
            tf_copy(fix + 16 * k, pre + 16 * k)
        elif ppos[k] >= 0:
            tf_copy(fix + 16 * k, base + 16 * k)
        else:
            tf_compose(fix + 16 * k, pre + 16 * k, base + 16 * k)


cdef Py_ssize_t _poses_q4(double* o, const double* Q, Py_ssize_t b0, Py_ssize_t b1,
                          Py_ssize_t n, Py_ssize_t nq, Py_ssize_t nj, const double* base,
                          const double* pre, const Py_ssize_t* ppos, const Py_ssize_t* jrow,
                          const pos_joint* rows, const double* fix, double* lanes,
                          int simd, const _pick* pk) noexcept nogil:
    """``_poses_q`` (the same bits and return value) four configurations
    at a time in the lanes of AVX (``pos_poses4``, SIMD level ``simd`` >=
    1), the rest one by one.  Per four: the angles of the joints that have
    one, their sines and cosines together (``pos_sincos_n_simd``: the bits
    of ``pos_sincos``), the local transforms of free and ball joints one
    lane at a time (``_joint_local``); a four with a joint that gives no
    motion goes through ``_poses_q``, which finds it.  ``pk``: as for
    ``_poses_q`` (the lanes skip the positions no selected one needs, and
    write the selected at the end of a four).  ``fix``:
    ``_poses_fix``; ``lanes``: room for ``60 * nj + 48 * (n + 2)``
    doubles."""
    cdef double* sc = lanes
    cdef double* ss = sc + 4 * nj
    cdef double* cs = ss + 4 * nj
    cdef double* ql = cs + 4 * nj
    cdef double* work = ql + 48 * nj
    cdef double loc[16]
    cdef Py_ssize_t b = b0, k, na, nf, ln, e
    cdef const pos_joint* r
    cdef const double* v
    cdef bint ok
    pos_zeroupper()
    while b + 4 <= b1:
        na = 0
        nf = 0
        ok = True
        for k in range(n):
            if jrow[k] < 0:
                continue
            r = &rows[jrow[k]]
            if r.type == POS_JOINT_REVOLUTE or r.type == POS_JOINT_PLANAR:
                for ln in range(4):
                    _joint_angle(r, Q + nq * (b + ln), sc + 4 * na + ln)
                    ok = ok and isfinite(sc[4 * na + ln])
                na += 1
            elif r.type == POS_JOINT_PRISMATIC:
                for ln in range(4):
                    v = Q + nq * (b + ln) + r.qi
                    ok = ok and isfinite(r.mult * v[0] + r.offset)
            else:
                for ln in range(4):
                    ok = _joint_local(loc, r, Q + nq * (b + ln)) and ok
                    for e in range(12):
                        ql[48 * nf + 4 * e + ln] = loc[e]
                nf += 1
        if not ok:
            k = _poses_q(o, Q, b, b + 4, n, nq, base, pre, ppos, jrow, rows, pk)
            if k >= 0:
                return k
            b += 4
            continue
        pos_sincos_n_simd(sc, ss, cs, <long>(4 * na), simd)
        if pk == NULL:
            pos_poses4(o + 16 * n * b, n, ppos, jrow, rows, fix, Q + nq * b, nq, ss, cs, ql,
                       work, NULL, n, NULL)
        else:
            pos_poses4(o + 16 * pk.nsel * b, n, ppos, jrow, rows, fix, Q + nq * b, nq, ss, cs,
                       ql, work, pk.sel, pk.nsel, pk.need)
        pos_zeroupper()
        b += 4
    if b < b1:
        return _poses_q(o, Q, b, b1, n, nq, base, pre, ppos, jrow, rows, pk)
    return -1


cdef inline void _heap_push(Py_ssize_t* h, Py_ssize_t* m, Py_ssize_t v) noexcept nogil:
    cdef Py_ssize_t i = m[0], up
    m[0] += 1
    while i > 0:
        up = (i - 1) >> 1
        if h[up] <= v:
            break
        h[i] = h[up]
        i = up
    h[i] = v


cdef inline Py_ssize_t _heap_pop(Py_ssize_t* h, Py_ssize_t* m) noexcept nogil:
    cdef Py_ssize_t top = h[0], v, i = 0, c
    m[0] -= 1
    v = h[m[0]]
    while True:
        c = 2 * i + 1
        if c >= m[0]:
            break
        if c + 1 < m[0] and h[c + 1] < h[c]:
            c += 1
        if h[c] >= v:
            break
        h[i] = h[c]
        i = c
    if m[0] > 0:
        h[i] = v
    return top


cdef Py_ssize_t _parents_first(Py_ssize_t n, const Py_ssize_t* parent,
                               Py_ssize_t* order) noexcept nogil:
    """The one parents-first order (the registry's plan, a URDF's links):
    items ``0 .. n-1``, ``parent[i]`` the parent's index (-1: a root, -2 or
    less: absent), written into ``order`` roots first, each after its
    parent, otherwise earliest index first (a binary heap of the items
    whose parent is placed).  Returns how many were placed (items under an
    absent parent or in a cycle are not), -1 if out of memory."""
    cdef Py_ssize_t* mem = <Py_ssize_t*>PyMem_RawMalloc(3 * max(n, 1) * sizeof(Py_ssize_t))
    if mem == NULL:
        return -1
    cdef Py_ssize_t* heap = mem
    cdef Py_ssize_t* first_kid = mem + max(n, 1)
    cdef Py_ssize_t* next_kid = first_kid + max(n, 1)
    cdef Py_ssize_t i, m = 0, k = 0, c, p
    for i in range(n):
        first_kid[i] = -1
    for i in range(n - 1, -1, -1):
        p = parent[i]
        if p == -1:
            _heap_push(heap, &m, i)
        elif 0 <= p < n:
            next_kid[i] = first_kid[p]
            first_kid[p] = i
    while m > 0:
        i = _heap_pop(heap, &m)
        order[k] = i
        k += 1
        c = first_kid[i]
        while c >= 0:
            _heap_push(heap, &m, c)
            c = next_kid[c]
    PyMem_RawFree(mem)
    return k


def parents_first(parents):
    """Positions ``0 .. len(parents)-1`` parents first, otherwise in order:
    the registry's plan order (``_parents_first``) for items whose parent
    is ``parents[i]`` (a position, or -1 for a root).  Items under no root
    (a cycle) are left out."""
    cdef Py_ssize_t n = len(parents), i, placed
    cdef Py_ssize_t* mem = <Py_ssize_t*>PyMem_Malloc(2 * max(n, 1) * sizeof(Py_ssize_t))
    if mem == NULL:
        raise MemoryError()
    try:
        for i in range(n):
            p = parents[i]
            if not (p == -1 or 0 <= p < n):
                raise ValueError(f"parents_first: parents[{i}] = {p!r} is not -1 or a "
                                 f"position < {n}")
            mem[i] = p
        placed = _parents_first(n, mem, mem + max(n, 1))
        if placed < 0:
            raise MemoryError()
        return [mem[max(n, 1) + i] for i in range(placed)]
    finally:
        PyMem_Free(mem)


def all_finite(cnp.ndarray a):
    """True when every value of the float64 C-contiguous array ``a`` is finite."""
    cdef double* d = _f64(a)
    cdef Py_ssize_t i
    for i in range(a.size):
        if not isfinite(d[i]):
            return False
    return True


def relink(list nodes, list parents):
    """Link unpickled nodes: ``nodes[i]`` (None: a WCS handle, skipped) under
    ``parents[i]``: a position before ``i`` in ``nodes``, or a ``Coordsys``
    outside (a WCS handle: the world)."""
    cdef Py_ssize_t i
    cdef Node node, up
    for i in range(len(nodes)):
        if nodes[i] is None:
            continue
        node = nodes[i]
        p = parents[i]
        if isinstance(p, int) and not isinstance(p, bool):
            if not 0 <= p < i or nodes[p] is None:
                raise ValueError("corrupt pickled registry: bad parent position")
            up = nodes[p]
        elif isinstance(p, Coordsys):
            up = (<Coordsys>p).node
        else:
            raise ValueError("corrupt pickled registry: bad parent")
        if node.parent is up:
            continue        # linked already (it was on the chain of an outside parent)
        if node.parent is not None or node.c.parent != NULL:
            raise ValueError("corrupt pickled registry: node already linked")
        if up is not None and up.c.kind != node.c.kind:
            raise ValueError("corrupt pickled registry: mixed traits")
        node_attach(node, up)    # new nodes, parents first: no cycle


def wrap(Node node):
    """A plain ``Coordsys`` handle on ``node``."""
    return coordsys_from_node(node, node.c.kind)


# -- motion: Jacobians -------------------------------------------------------------------

cdef inline bint _revolute_prismatic(const pos_joint* rows, Py_ssize_t nk) noexcept nogil:
    """True for a path of ``nk >= 1`` joints, all revolute or prismatic
    (what ``pos_jac4`` takes)."""
    cdef Py_ssize_t i
    for i in range(nk):
        if rows[i].type != POS_JOINT_REVOLUTE and rows[i].type != POS_JOINT_PRISMATIC:
            return False
    return nk >= 1


cdef Py_ssize_t _rows_refused(const double* Q, Py_ssize_t B, Py_ssize_t nq, Py_ssize_t nk,
                              const pos_joint* rows) noexcept nogil:
    """-1, or ``b * nk + i`` for the first configuration ``b`` of ``Q``
    whose values of joint ``i`` on the path give no motion (where
    ``_joint_motion_sc`` would return False: a zero quaternion, or a mimic's
    ``mult * q + offset`` not finite; ``Q`` itself is finite)."""
    cdef Py_ssize_t b, i
    cdef const pos_joint* r
    cdef const double* v
    cdef double u[4]
    for b in range(B):
        for i in range(nk):
            r = &rows[i]
            v = Q + nq * b + r.qi
            if r.type == POS_JOINT_REVOLUTE or r.type == POS_JOINT_PRISMATIC:
                if not isfinite(r.mult * v[0] + r.offset):
                    return b * nk + i
            elif r.type == POS_JOINT_FREE or r.type == POS_JOINT_BALL:
                if not _unit_quat(u, v + 3 if r.type == POS_JOINT_FREE else v):
                    return b * nk + i
    return -1


cdef void _jacobians(double* out, const double* Q, Py_ssize_t b0, Py_ssize_t b1,
                     Py_ssize_t nq, Py_ssize_t nv, Py_ssize_t nk, const double* F,
                     const pos_joint* rows, int frame, double* ap, Py_ssize_t bs,
                     double* sc, int simd, double* w4) noexcept nogil:
    """Jacobians for configurations ``b0 .. b1`` (see Registry.jacobian_c).

    The frame's world pose is ``J_0 J_1 ... J_{nk-1} F[nk]``, with ``J_i``
    joint i's ``origin @ motion(values)`` (its origin holding the fixed
    transforms before it: ``_jac_copy``).  The world pose ``[R_i | p_i]``
    of joint i's link (after its motion) gives its columns, one per
    velocity coordinate, each a unit motion along or about a world axis
    ``a`` through ``p_i``: for a revolute or prismatic joint ``a = R_i
    axis`` (a rotation about or a translation along the axis moves
    neither, so ``p_i`` is on it); free, planar and ball joints move with
    Pinocchio's velocity in the joint's own frame after the motion: free
    ``[v; w]`` along and about ``R_i``'s columns, planar ``vx, vy`` along
    its first two and ``wz`` about its third, ball ``w`` about its three.

    Blocks of ``bs`` configurations at a time: the sines and cosines of
    their angles together (``pos_sincos_n_simd`` at SIMD level ``simd``:
    the same bits as one at a time; ``sc`` room for ``3 * (bs * nk + 3)``
    doubles: angles, sines, cosines, each padded to whole groups of four
    lanes), then joint by joint across the block (``ap``: room for
    ``16 * bs * nk`` doubles, the ``[R_i | p_i]``), so that a joint's
    motion reads its product with the origin long after it was stored
    (read at once, the 16-byte loads of half-overwritten lines stall).
    ``w4``: NULL, or for a path of revolute and prismatic joints room for
    ``pos_jac4`` (``48 * (nk + 1) + 24 * nv`` doubles), which then takes
    four configurations of a block at a time."""
    cdef double cur[16]
    cdef double pr[3]
    cdef double* J
    cdef double* W
    cdef double* ss = sc + (bs * nk + 3)
    cdef double* cs = sc + 2 * (bs * nk + 3)
    cdef Py_ssize_t b, i, e, n, na, k, m, k4
    cdef double x
    pos_zeroupper()
    e = b0
    while e < b1:
        b = e
        e = min(b1, b + bs)
        m = e - b
        # the angles, joint by joint: sc[a * m + k] for the a-th joint with one
        na = 0
        for i in range(nk):
            if _joint_angle(&rows[i], Q + nq * b, &x):
                for k in range(m):
                    _joint_angle(&rows[i], Q + nq * (b + k), sc + na * m + k)
                na += 1
        n = na * m
        if simd >= 1:           # whole groups of four lanes (the same bits)
            while n % 4:
                sc[n] = 0.0
                n += 1
        pos_sincos_n_simd(sc, ss, cs, <long>n, simd)
        pos_zeroupper()
        # four configurations at a time in the lanes of AVX (pos_jac4: the
        # same bits), the rest one by one
        k4 = 0
        if w4 != NULL:
            while k4 + 4 <= m:
                pos_jac4(out + 6 * nv * (b + k4), nv, nk, rows, F + 16 * nk, Q + nq * (b + k4),
                         nq, ss + k4, cs + k4, m, frame == JAC_WORLD, frame == JAC_LOCAL, w4)
                k4 += 4
            pos_zeroupper()
        na = 0
        for i in range(nk):
            for k in range(k4, m):
                W = ap + 16 * (nk * k + i)
                if i == 0:
                    tf_copy(W, rows[0].origin)
                else:
                    tf_compose(W, W - 16, rows[i].origin)
            n = na * m if _joint_angle(&rows[i], Q + nq * b, &x) else -1
            for k in range(k4, m):
                # (the values are checked: _rows_refused)
                if n >= 0:
                    _joint_motion_sc(ap + 16 * (nk * k + i), &rows[i], Q + nq * (b + k),
                                     ss[n + k], cs[n + k])
                else:
                    _joint_motion_sc(ap + 16 * (nk * k + i), &rows[i], Q + nq * (b + k),
                                     0.0, 1.0)
            if n >= 0:
                na += 1
        for k in range(k4, m):
            J = out + 6 * nv * (b + k)
            W = ap + 16 * nk * k
            memset(J, 0, 6 * nv * sizeof(double))
            if nk == 0:
                tf_copy(cur, F)
            else:
                tf_compose(cur, W + 16 * (nk - 1), F + 16 * nk)
            if frame == JAC_WORLD:
                pr[0] = 0.0
                pr[1] = 0.0
                pr[2] = 0.0
            else:
                pr[0] = cur[3]
                pr[1] = cur[7]
                pr[2] = cur[11]
            for i in range(nk):
                _jac_joint(J, nv, &rows[i], W + 16 * i, pr, cur, frame)


cdef inline void _jac_joint(double* J, Py_ssize_t nv, const pos_joint* r, const double* w,
                            const double* pr, const double* cur, int frame) noexcept nogil:
    """The columns of joint row ``r``, whose link's world pose is ``w``
    (``[R | p]``, row-major 3x4), added into ``J`` (see _jacobians)."""
    cdef double a[3]
    cdef const double* x
    cdef int k
    if r.type == POS_JOINT_REVOLUTE or r.type == POS_JOINT_PRISMATIC:
        x = &r.axis[0]
        a[0] = w[0] * x[0] + w[1] * x[1] + w[2] * x[2]
        a[1] = w[4] * x[0] + w[5] * x[1] + w[6] * x[2]
        a[2] = w[8] * x[0] + w[9] * x[1] + w[10] * x[2]
        _jac_column(J, nv, r.vi, a, w, r.type == POS_JOINT_REVOLUTE, pr, cur, frame, r.mult)
        return
    for k in range(3):              # the link's axes: the columns of R
        a[0] = w[k]
        a[1] = w[4 + k]
        a[2] = w[8 + k]
        if r.type == POS_JOINT_FREE:
            _jac_column(J, nv, r.vi + k, a, w, False, pr, cur, frame, 1.0)
            _jac_column(J, nv, r.vi + 3 + k, a, w, True, pr, cur, frame, 1.0)
        elif r.type == POS_JOINT_PLANAR:
            _jac_column(J, nv, r.vi + k, a, w, k == 2, pr, cur, frame, 1.0)
        else:                       # ball
            _jac_column(J, nv, r.vi + k, a, w, True, pr, cur, frame, 1.0)


cdef inline void _jac_column(double* J, Py_ssize_t nv, Py_ssize_t col, const double* a,
                             const double* w, bint about, const double* pr,
                             const double* cur, int frame, double mult) noexcept nogil:
    """``J[:, col] += mult *`` the velocity per unit motion about (``about``)
    or along the world axis ``a`` through ``p = (w[3], w[7], w[11])``:
    ``[a x (p_ref - p); a]`` or ``[a; 0]``, the linear part that of the
    point at ``p_ref`` moving with the frame (``pr``: the world origin for
    JAC_WORLD, Pinocchio's WORLD, the spatial velocity; the frame's origin
    otherwise); JAC_LOCAL then rotates both into the frame's axes (the
    columns of ``cur``).  A mimic adds ``mult`` times its column to its
    driver's."""
    cdef double lin[3]
    cdef double ang[3]
    cdef double c[6]
    cdef double d0, d1, d2
    cdef int e
    if about:
        d0 = pr[0] - w[3]
        d1 = pr[1] - w[7]
        d2 = pr[2] - w[11]
        lin[0] = a[1] * d2 - a[2] * d1
        lin[1] = a[2] * d0 - a[0] * d2
        lin[2] = a[0] * d1 - a[1] * d0
        ang[0] = a[0]
        ang[1] = a[1]
        ang[2] = a[2]
    else:
        lin[0] = a[0]
        lin[1] = a[1]
        lin[2] = a[2]
        ang[0] = 0.0
        ang[1] = 0.0
        ang[2] = 0.0
    if frame == JAC_LOCAL:         # R^T: the frame's axes are cur's columns
        for e in range(3):
            c[e] = cur[e] * lin[0] + cur[4 + e] * lin[1] + cur[8 + e] * lin[2]
            c[3 + e] = cur[e] * ang[0] + cur[4 + e] * ang[1] + cur[8 + e] * ang[2]
    else:
        for e in range(3):
            c[e] = lin[e]
            c[3 + e] = ang[e]
    for e in range(6):
        J[nv * e + col] += mult * c[e]
