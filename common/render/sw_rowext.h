/* sw_rowext.h: where each cell row of an encoding holds anything, in a
 * compact index beside the encoding, for the compositing walk.
 *
 * The walk tests a block's rows against its scanlines' open pixels before
 * it reads them.  Taken from the rows themselves, that test reads a row's
 * 40-byte header and its first and last runs, three cache misses for a row
 * that is mostly passed over closed pixels; here it is 8 bytes, and a
 * block's rows of one layer share a cache line.  Each layer also keeps its
 * first and last non-empty row, so a block passes a layer whose rows it
 * does not read without looking at them.
 *
 * The index owns its arrays and only reads the encoding, which must keep
 * its rows while the index is used (sw_composite_job.ext).  An index is an
 * acceleration only: a job without one composites the same image.
 */
#ifndef SW_ROWEXT_H
#define SW_ROWEXT_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_error.h"

/* Cells c0 .. c1 (c0 > c1: none). */
typedef struct sw_rowext_span {
  int32_t c0, c1;
} sw_rowext_span;

typedef struct sw_rowext {
  size_t layers, nj;
  /* layers * nj, as the encoding's rows: the first cell of a row's first
   * run to the last cell of its last, clipped to the last cell (n[0] - 1). */
  sw_rowext_span *row;
  /* layers: the first and last row j of the layer with a run. */
  sw_rowext_span *layer;
} sw_rowext;

/* Cells *c0 .. *c1 of one row that its runs cover, up to cell `last`
 * (n[0] - 1); *c0 > *c1 when none: what the index holds for the row. */
static inline void
sw_rowext_of(const sw_enc_row *er, long last, long *c0, long *c1)
{
  *c0 = 1;
  *c1 = 0;
  if (er->nruns == 0)
    return;
  const sw_run *b = &er->runs[er->nruns - 1];
  const long end = (long)b->start + (long)b->len - 1;
  *c0 = (long)er->runs[0].start;
  *c1 = end < last ? end : last;
}

/* The index of e (any depth); SW_ETOOBIG when its cells do not fit the
 * index's 32 bits, SW_ENOMEM. */
int sw_rowext_build(sw_rowext **out, const sw_encoding *e, sw_diag *diag);
void sw_rowext_free(sw_rowext *x);   /* accepts NULL */

#endif
