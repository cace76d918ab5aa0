# cython: language_level=3
from ninpos._coordsys cimport Coordsys
from ninpos._kernels cimport (
    POS_AFFINE3,
    POS_ERR_HOP_LIMIT,
    POS_ERR_NOMEM,
    POS_ERR_SINGULAR,
    POS_OK,
    POS_RIGID2,
    POS_RIGID3,
    pos_cpu_simd,
    tf_check,
    tf_compose,
    tf_invert_affine,
)
from ninpos._node cimport node_walk, pos_node


def codes():
    return dict(POS_OK=POS_OK, POS_ERR_HOP_LIMIT=POS_ERR_HOP_LIMIT,
                POS_ERR_SINGULAR=POS_ERR_SINGULAR, POS_ERR_NOMEM=POS_ERR_NOMEM,
                POS_RIGID3=POS_RIGID3, POS_AFFINE3=POS_AFFINE3, POS_RIGID2=POS_RIGID2,
                simd=pos_cpu_simd())


cdef void _fill(double* m, object a):
    cdef int i
    for i in range(16):
        m[i] = a[i]


def compose(a, b):
    cdef double ma[16]
    cdef double mb[16]
    _fill(ma, a)
    _fill(mb, b)
    tf_compose(ma, ma, mb)
    return [ma[i] for i in range(16)]


def invert_affine(a):
    cdef double m[16]
    _fill(m, a)
    cdef int rc = tf_invert_affine(m, m)
    return rc, [m[i] for i in range(16)]


def check(a, int kind):
    cdef double m[16]
    _fill(m, a)
    return tf_check(m, kind)


def node_fields(Coordsys cs):
    cdef const pos_node* n = &cs.node.c
    return dict(kind=n.kind, locked=n.locked, has_parent=n.parent != NULL,
                local=[n.local[i] for i in range(16)])


def walk(Coordsys cs, long hop_limit):
    cdef double m[16]
    cdef int rc
    with nogil:
        rc = node_walk(&cs.node.c, hop_limit, m)
    return rc, [m[i] for i in range(16)] if rc == POS_OK else None
