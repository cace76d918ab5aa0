/* ninpos: ROS transform messages in C -- the conversions of a
 * geometry_msgs/TransformStamped and a decoder of serialised TFMessages.
 *
 * Conversions (one rule each, shared by ninpos._ros.from_ros, ros_stamp and
 * the decoder, so that a bag read in bulk gives the bits of the per-message
 * path):
 *   pos_ros_transform  translation + quaternion -> 4x4: tf2's rule (refuse a
 *                      quaternion whose squared norm, summed exactly as
 *                      math.fsum does, is more than 1e-2 from 1), then
 *                      transforms.from_quaternion (pos_quat_any_to_tf);
 *   pos_ros_stamp      (sec, nanosec) -> float seconds: the exact int64 of
 *                      nanoseconds, rounded to a double, divided by 1e9.
 *
 * The decoder reads the bytes a bag stores for one tf2_msgs/TFMessage (or
 * ROS 1 tf/tfMessage, the same layout):
 *   ROS 1   little endian, packed: uint32 count, then per transform
 *           Header {uint32 seq, int32 secs, uint32 nsecs, string frame_id},
 *           string child_frame_id, 7 float64 (translation x y z, rotation
 *           x y z w); a string is a uint32 length and that many bytes.
 *   ROS 2   CDR: a 4-byte encapsulation header (00 00 big endian, 00 01
 *           little endian, then 2 option bytes), then the payload, every
 *           primitive aligned to its size relative to the payload's start
 *           (so a float64 after a string may be preceded by up to 7 bytes
 *           of padding); a string's uint32 length counts its terminating
 *           NUL, which is not part of the name.
 * (sec is read signed, as rosbags reads it for both ROS versions.)  Every
 * length is checked against the bytes left before it is used: malformed or
 * truncated bytes return a status, never a read past the buffer.  Bytes
 * after the last transform are ignored (CDR pads messages).
 *
 * All functions are static inline, pure C on caller-owned memory, safe
 * without the GIL.
 */
#ifndef NINPOS_POS_ROSMSG_H
#define NINPOS_POS_ROSMSG_H

#include <Python.h>   /* Py_ssize_t (already included by every Cython module) */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "pos_status.h"
#include "pos_rotations.h"

/* tf2's QUATERNION_NORMALIZATION_TOLERANCE, on the squared norm. */
#define POS_ROS_QUAT_NORM2_TOL 1e-2

/* Status of pos_ros_transform. */
enum pos_ros_tf_status {
    POS_ROS_TF_OK = 0,
    /* 1 .. 7: 1 + the index of the first non-finite value, in the order
       translation x y z, rotation x y z w */
    POS_ROS_TF_NOT_UNIT = 8       /* squared norm more than 1e-2 from 1 */
};

/* Status of the decoder. */
enum pos_rosmsg_status {
    POS_ROSMSG_OK = 0,
    POS_ROSMSG_TRUNCATED = 1,     /* a field runs past the end of the bytes */
    POS_ROSMSG_ENCAPSULATION = 2, /* not plain CDR (header 00 00 or 00 01) */
    POS_ROSMSG_COUNT = 3,         /* more transforms announced than bytes hold */
    POS_ROSMSG_STRING = 4         /* a CDR string of length 0 (no terminator) */
};

/* The exactly rounded sum of v[0 .. 4), as CPython's math.fsum computes it
   (Shewchuk's partials, then its half-even fix across partials).  A sum of
   finite values that overflows gives +-inf (math.fsum raises there), an
   infinite value gives that infinity; NaN is not expected. */
static inline double pos_fsum4(const double* v) {
    double p[4];                   /* the partials: at most one per value */
    double x, y, t, hi, lo = 0.0, yr;
    int n = 0, i, j, k;
    for (k = 0; k < 4; k++) {
        x = v[k];
        if (!isfinite(x)) return x;
        for (i = j = 0; j < n; j++) {
            y = p[j];
            if (fabs(x) < fabs(y)) {
                t = x;
                x = y;
                y = t;
            }
            hi = x + y;
            yr = hi - x;
            lo = y - yr;
            if (lo != 0.0) p[i++] = lo;
            x = hi;
        }
        n = i;
        if (x != 0.0) {
            if (!isfinite(x)) return x;
            p[n++] = x;
        }
    }
    hi = 0.0;
    if (n > 0) {
        hi = p[--n];
        while (n > 0) {
            x = hi;
            y = p[--n];
            hi = x + y;
            yr = hi - x;
            lo = y - yr;
            if (lo != 0.0) break;
        }
        if (n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0))) {
            y = lo * 2.0;
            x = hi + y;
            yr = x - hi;
            if (y == yr) hi = x;
        }
    }
    return hi;
}

/* out16 = the transform of translation t (x, y, z) and rotation q (x, y, z,
   w), as ninpos.transforms.from_ros makes it; *norm2 = the quaternion's
   squared norm (set when the values are finite).  Returns POS_ROS_TF_OK,
   1 + the index of the first non-finite value, or POS_ROS_TF_NOT_UNIT;
   out16 is written only on success. */
static inline int pos_ros_transform(const double* t, const double* q, double* out16,
                                    double* norm2) {
    double sq[4];
    int i;
    for (i = 0; i < 3; i++)
        if (!isfinite(t[i])) return 1 + i;
    for (i = 0; i < 4; i++)
        if (!isfinite(q[i])) return 4 + i;
    for (i = 0; i < 4; i++) sq[i] = q[i] * q[i];
    *norm2 = pos_fsum4(sq);
    if (!(fabs(*norm2 - 1.0) <= POS_ROS_QUAT_NORM2_TOL)) return POS_ROS_TF_NOT_UNIT;
    if (pos_quat_any_to_tf(out16, q, 0) != POS_OK) return POS_ROS_TF_NOT_UNIT;
    out16[3] = t[0];
    out16[7] = t[1];
    out16[11] = t[2];
    return POS_ROS_TF_OK;
}

/* A ROS time as float seconds: float(sec * 1e9 + nanosec) / 1e9 with the
   sum exact (|sec| < 2^33 keeps it within int64). */
static inline double pos_ros_stamp(int64_t sec, int64_t nanosec) {
    return (double)(sec * 1000000000LL + nanosec) / 1e9;
}

/* -- the decoder ------------------------------------------------------------------- */

/* One transform of a message, as read (ids not yet decoded). */
typedef struct pos_tf_rec {
    int64_t sec;              /* header.stamp.sec (ROS 1 secs) */
    int64_t nanosec;          /* header.stamp.nanosec (ROS 1 nsecs) */
    Py_ssize_t parent;        /* header.frame_id: offset in the bytes, after a leading '/' */
    Py_ssize_t parent_len;    /* its length in bytes (0: empty) */
    Py_ssize_t child;         /* child_frame_id: offset, after a leading '/' */
    Py_ssize_t child_len;
    double t[3];              /* transform.translation x, y, z */
    double q[4];              /* transform.rotation x, y, z, w */
} pos_tf_rec;

/* A cursor over the bytes of one message. */
typedef struct pos_rosmsg_reader {
    const unsigned char* b;   /* the bytes */
    Py_ssize_t n;             /* their length */
    Py_ssize_t pos;           /* next byte to read */
    Py_ssize_t origin;        /* where alignment is counted from (the CDR payload) */
    int cdr;                  /* 1: CDR (aligned), 0: ROS 1 (packed) */
    int swap;                 /* 1: the data's byte order is not the host's */
} pos_rosmsg_reader;

/* Smallest serialised transform (empty strings, no padding): bounds the
   count a message may announce before anything is allocated for it. */
#define POS_ROSMSG_MIN_TF 72

static inline int pos_host_little(void) {
    const uint16_t one = 1;
    unsigned char c;
    memcpy(&c, &one, 1);
    return c == 1;
}

/* Skip the padding before a primitive of `size` bytes (CDR only). */
static inline int pos_rd_align(pos_rosmsg_reader* r, Py_ssize_t size) {
    Py_ssize_t off;
    if (!r->cdr) return POS_ROSMSG_OK;
    off = (r->pos - r->origin) % size;
    if (off == 0) return POS_ROSMSG_OK;
    if (r->n - r->pos < size - off) return POS_ROSMSG_TRUNCATED;
    r->pos += size - off;
    return POS_ROSMSG_OK;
}

/* Read `size` (4 or 8) bytes in the data's order into out (host order). */
static inline int pos_rd_raw(pos_rosmsg_reader* r, Py_ssize_t size, unsigned char* out) {
    Py_ssize_t i;
    int rc = pos_rd_align(r, size);
    if (rc != POS_ROSMSG_OK) return rc;
    if (r->n - r->pos < size) return POS_ROSMSG_TRUNCATED;
    if (r->swap) {
        for (i = 0; i < size; i++) out[i] = r->b[r->pos + size - 1 - i];
    } else {
        memcpy(out, r->b + r->pos, (size_t)size);
    }
    r->pos += size;
    return POS_ROSMSG_OK;
}

static inline int pos_rd_u32(pos_rosmsg_reader* r, uint32_t* v) {
    return pos_rd_raw(r, 4, (unsigned char*)v);
}

static inline int pos_rd_f64(pos_rosmsg_reader* r, double* v) {
    return pos_rd_raw(r, 8, (unsigned char*)v);
}

/* A string: *off and *len of its characters in the bytes, a leading '/'
   left out. */
static inline int pos_rd_string(pos_rosmsg_reader* r, Py_ssize_t* off, Py_ssize_t* len) {
    uint32_t size;
    int rc = pos_rd_u32(r, &size);
    if (rc != POS_ROSMSG_OK) return rc;
    if ((uint64_t)size > (uint64_t)(r->n - r->pos)) return POS_ROSMSG_TRUNCATED;
    *off = r->pos;
    *len = (Py_ssize_t)size;
    r->pos += (Py_ssize_t)size;
    if (r->cdr) {                  /* the length counts the terminating NUL */
        if (size == 0) return POS_ROSMSG_STRING;
        *len -= 1;
    }
    if (*len > 0 && r->b[*off] == '/') {
        *off += 1;
        *len -= 1;
    }
    return POS_ROSMSG_OK;
}

/* Start reading a message of n bytes (ros1: ROS 1 serialisation, else
   CDR): *count = the transforms it announces. */
static inline int pos_rosmsg_begin(pos_rosmsg_reader* r, const unsigned char* b, Py_ssize_t n,
                                   int ros1, Py_ssize_t* count) {
    uint32_t c;
    int rc, little;
    r->b = b;
    r->n = n;
    r->pos = 0;
    r->origin = 0;
    r->cdr = !ros1;
    little = 1;
    if (!ros1) {
        if (n < 4) return POS_ROSMSG_TRUNCATED;
        if (b[0] != 0 || b[1] > 1) return POS_ROSMSG_ENCAPSULATION;
        little = b[1] == 1;
        r->pos = r->origin = 4;
    }
    r->swap = little != pos_host_little();
    rc = pos_rd_u32(r, &c);
    if (rc != POS_ROSMSG_OK) return rc;
    if ((uint64_t)c > (uint64_t)(r->n - r->pos) / POS_ROSMSG_MIN_TF) return POS_ROSMSG_COUNT;
    *count = (Py_ssize_t)c;
    return POS_ROSMSG_OK;
}

/* Read the next transform into rec. */
static inline int pos_rosmsg_next(pos_rosmsg_reader* r, pos_tf_rec* rec) {
    uint32_t u;
    int rc, i;
    if (!r->cdr) {                 /* Header.seq */
        if ((rc = pos_rd_u32(r, &u)) != POS_ROSMSG_OK) return rc;
    }
    if ((rc = pos_rd_u32(r, &u)) != POS_ROSMSG_OK) return rc;
    rec->sec = (int64_t)(int32_t)u;
    if ((rc = pos_rd_u32(r, &u)) != POS_ROSMSG_OK) return rc;
    rec->nanosec = (int64_t)u;
    if ((rc = pos_rd_string(r, &rec->parent, &rec->parent_len)) != POS_ROSMSG_OK) return rc;
    if ((rc = pos_rd_string(r, &rec->child, &rec->child_len)) != POS_ROSMSG_OK) return rc;
    for (i = 0; i < 3; i++)
        if ((rc = pos_rd_f64(r, rec->t + i)) != POS_ROSMSG_OK) return rc;
    for (i = 0; i < 4; i++)
        if ((rc = pos_rd_f64(r, rec->q + i)) != POS_ROSMSG_OK) return rc;
    return POS_ROSMSG_OK;
}

#endif /* NINPOS_POS_ROSMSG_H */
