/* ninpos: status codes, transform kinds and the tolerances of the checks.
 *
 * Every kernel and walk that can fail returns one of these codes (POS_OK is
 * 0) and never touches Python; the Python boundary turns them into
 * exceptions.  Declared for Cython in ninpos/_kernels.pxd; the opaque C API
 * (ninpos/capi.pxd) redeclares the same values with a NINPOS_ prefix, and
 * ninpos.capi refuses to import if they ever differ.
 */
#ifndef NINPOS_POS_STATUS_H
#define NINPOS_POS_STATUS_H

enum pos_status {
    POS_OK = 0,
    POS_ERR_HOP_LIMIT = 1,       /* a walk needed more hops than allowed */
    POS_ERR_SINGULAR = 2,        /* an affine transform could not be inverted */
    POS_ERR_NONFINITE = 3,       /* NaN or inf in a transform */
    POS_ERR_LAST_ROW = 4,        /* last row is not exactly 0 0 0 1 */
    POS_ERR_NOT_ORTHONORMAL = 5, /* linear part not a rotation (POS_ORTHO_TOL) */
    POS_ERR_REFLECTION = 6,      /* orthonormal but det -1 */
    POS_ERR_NOT_PLANAR = 7,      /* planar (Rigid2) embedding violated */
    POS_ERR_NOMEM = 8,           /* out of memory */
    POS_ERR_ZERO_NORM = 9,       /* zero quaternion or zero rotation axis */
    POS_ERR_EXTRAPOLATION = 10,  /* a stamp outside the samples a node holds */
    /* New codes are appended above this line, with the next free value. */
    /* The C API's own argument checks (never returned by a kernel). */
    POS_ERR_KIND = 32,           /* traits mismatch or unknown kind */
    POS_ERR_ARG = 33             /* NULL node or pointer, n < 0, hop_limit < 0 */
};

/* Kinds of transform: the traits ids stored in each node (Traits.kind). */
enum pos_kind {
    POS_RIGID3 = 0,
    POS_AFFINE3 = 1,
    POS_OFFSET3 = 2,
    POS_RIGID2 = 3
};

/* Tolerance of the rigid check: |R^T R - I| <= 1e-6 entry-wise. */
#define POS_ORTHO_TOL 1e-6
/* An affine map is singular when |det| <= POS_SINGULAR_RTOL * (product of
   the row norms of its linear part): Hadamard's bound makes it scale-free. */
#define POS_SINGULAR_RTOL 1e-12

#endif /* NINPOS_POS_STATUS_H */
