/* Build-time defaults of ninpos.
 *
 * POS_OFFSET_DEFAULT_HOP_LIMIT is the default hop_limit of every walk
 * (ninpos.pos_offset_default_hop_limit).  Building with the environment
 * variable of the same name set defines the macro on the compiler's command
 * line (see setup.py); this is the one place where its default is written.
 *
 * POS_NO_HOP_LIMIT is "no hop limit": the one spelling, in C and (as
 * ninpos.NO_HOP_LIMIT) in Python.  LONG_MAX, the largest hop_limit a C long
 * holds on every platform (32-bit longs included); walks over an acyclic
 * tree end before it.
 */
#ifndef NINPOS_POS_DEFAULTS_H
#define NINPOS_POS_DEFAULTS_H

#include <limits.h>

#ifndef POS_OFFSET_DEFAULT_HOP_LIMIT
#define POS_OFFSET_DEFAULT_HOP_LIMIT 1024
#endif

#define POS_NO_HOP_LIMIT LONG_MAX

#endif
