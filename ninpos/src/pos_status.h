/* Status codes of every ninpos kernel: POS_OK (0) or the reason of a failure.
 *
 * Kernels never touch Python; they return one of these and the Python
 * boundary turns it into an exception naming the argument.  The values are
 * part of the C API: they never change, new codes are appended.
 */
#ifndef NINPOS_POS_STATUS_H
#define NINPOS_POS_STATUS_H

enum pos_status {
    POS_OK = 0,
    POS_ERR_HOP_LIMIT = 1,       /* a walk needed more hops than allowed */
    POS_ERR_SINGULAR = 2,        /* an affine transform could not be inverted */
    POS_ERR_NONFINITE = 3,       /* NaN or inf in the input */
    POS_ERR_LAST_ROW = 4,        /* last row is not 0 0 0 1 */
    POS_ERR_NOT_ORTHONORMAL = 5, /* |R^T R - I| above the tolerance */
    POS_ERR_REFLECTION = 6,      /* orthonormal but det -1 */
    POS_ERR_NOT_PLANAR = 7,      /* planar (Rigid2) embedding violated */
    POS_ERR_NOMEM = 8,           /* out of memory */
    POS_ERR_ZERO_NORM = 9        /* zero quaternion or zero rotation axis */
};

#endif /* NINPOS_POS_STATUS_H */
