/* sw_rowz.h: the coordinator's cache of compressed encoding rows, so that
 * each row is deflated once per axis and scene, not once per worker and
 * frame (issue 11: about 1 s of the coordinator's one thread for the 30-40
 * MiB of rows a first frame sends).
 *
 * Each row is deflated alone (raw deflate, level 1, Z_RLE, ending in a
 * sync flush, so byte-aligned with no reference to what precedes it) with
 * its adler-32; sw_proto_encode_rows_cached (sw_proto_scene.h) joins the
 * rows a ROWS message sends into one ordinary zlib stream: a header, the
 * rows' blocks, an empty final block and the combined adler-32.  The
 * message is the same format as sw_proto_encode_rows' and inflates to the
 * same body.
 *
 * Memory: the cache holds at most cap bytes of compressed rows.  Rows of
 * the axes used longest ago go first; rows past the bound for the axis in
 * use are compressed for the message and not kept.  An axis whose encoding
 * changed (another pointer, or gradients now on or off) is dropped.
 */
#ifndef SW_ROWZ_H
#define SW_ROWZ_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"

#define SW_ROWZ_CACHE ((size_t)256 << 20)

typedef struct sw_rowz_row {
  uint8_t *z;       /* NULL: not cached */
  uint32_t zn;      /* compressed bytes */
  uint32_t adler;   /* of its raw bytes */
} sw_rowz_row;

typedef struct sw_rowz {
  const sw_encoding *enc[3];
  int grad[3];
  sw_rowz_row *rows[3];
  size_t nrows[3];
  uint64_t used[3];     /* the clock when each axis was last sent from */
  uint64_t clock;
  size_t bytes;         /* compressed bytes held */
  size_t cap;           /* 0: SW_ROWZ_CACHE */
  uint64_t deflated;    /* raw bytes deflated so far (for tests and reports) */
  uint8_t *raw, *tmp;   /* scratch: one row's raw and compressed bytes */
  size_t raw_cap, tmp_cap;
  void *zs;             /* the deflate stream, reset for every row */
} sw_rowz;

/* A zeroed sw_rowz is an empty cache with the default bound. */
void sw_rowz_clear(sw_rowz *c);   /* drops every row (a new scene) */
void sw_rowz_free(sw_rowz *c);    /* accepts a zeroed one */

#endif
