/* sw_rowplan.h: the coordinator's record of the encoding rows one worker
 * holds, and the messages that keep it: ROWS for the rows a frame needs
 * that the worker lacks, DROP_ROWS for the rows needed longest ago once
 * what it holds beyond the current frame's rows passes a bound.
 *
 * What a frame needs comes as row intervals, one per layer and strip
 * (sw_planes.h), and the plan costs what changes from frame to frame, not
 * the volume: per layer it keeps the interval the last frame needed (whose
 * rows carry that frame's stamp without being written one by one) and an
 * interval known to be held whole, so only rows entering a frame's
 * intervals are looked at; rows leaving take their stamp then.
 *
 * Each row held carries the stamp of the last frame that needed it.  Past
 * the bound, rows go in stamp order, oldest first (in axis and index order
 * within a stamp), down to 3/4 of the bound, so that drops come in batches
 * rather than every frame.  A row the current frame needs is never dropped.
 * Sizes are sw_encoding_row_bytes.  sw_cengine.h plans with it.
 */
#ifndef SW_ROWPLAN_H
#define SW_ROWPLAN_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_error.h"
#include "sw_planes.h"
#include "sw_proto.h"

typedef struct sw_rowplan {
  uint8_t *has[3];      /* rows held, per axis (nrows of that axis) */
  /* Per row held: the stamp of the last frame that needed it, but for the
   * rows inside live[a][k], whose stamp is live_t[a][k] when that is more. */
  uint32_t *used[3];
  sw_rowspan *live[3];  /* per layer: the rows the last frame to need the layer needed */
  uint32_t *live_t[3];  /* its stamp */
  sw_rowspan *whole[3]; /* per layer: rows every non-empty one of which is held */
  size_t ahead[3];      /* rows below it are held or empty (rows ahead of need) */
  size_t held;          /* bytes of the rows held, all axes */
  size_t needed;        /* of those, the current frame's */
  uint32_t needed_frame;
} sw_rowplan;

/* One call's frame: what it reads and the scratch it may use. */
typedef struct sw_rowplan_frame {
  const sw_encoding *encs[3]; /* the coordinator's, each axis the worker holds rows of */
  int axis;                   /* the frame's */
  /* The rows the worker's strips read: nwant sets of encs[axis]->layers
   * intervals (one a layer), empty rows included; pax[axis] their bytes. */
  const sw_rowspan *want;
  size_t nwant;
  const sw_planes_axis *pax;
  uint32_t stamp;             /* frames begun so far: >= 1, increasing */
  uint32_t id;                /* the frame id the messages carry */
  size_t cache;               /* bytes held beyond the frame's rows; SIZE_MAX: no bound */
  int shade;                  /* rows carry gradients */
  uint32_t *index;            /* scratch: the most rows of any axis in encs */
  uint32_t *dropped;          /* scratch, as long */
  struct sw_rowz *z;          /* rows deflated once (sw_rowz.h); NULL: deflate each time */
  int store;                  /* with z: rows not deflated yet go stored, not deflated */
  /* Called (when set) after each ROWS message appended to out: it may
   * write out's bytes to the worker (emit_id) and empty out, so that the
   * rows go on the link while the next are encoded; what it takes is added
   * to *emitted (when set).  Nonzero: an error, the messages stop. */
  int (*emit)(void *arg, int id, sw_msgbuf *out);
  void *emit_arg;
  int emit_id;
  size_t *emitted;
} sw_rowplan_frame;

/* A ROWS message carries about this many bytes of rows at most (one row
 * more), so that a worker decodes a frame's rows as they come. */
#define SW_ROWPLAN_CHUNK ((size_t)1 << 20)

/* Forgets every row (a worker lost, or a new one in its slot); accepts a
 * zeroed plan. */
void sw_rowplan_forget(sw_rowplan *p);
/* Appends to out the DROP_ROWS (one per axis) and ROWS that give the worker
 * the non-empty rows of fr->want within the bound (the ROWS in index
 * order, SW_ROWPLAN_CHUNK at a time), and records them as sent. */
int sw_rowplan_messages(sw_rowplan *p, const sw_rowplan_frame *fr, sw_msgbuf *out,
                        sw_diag *diag);
/* Bytes (sw_encoding_row_bytes) of the non-empty rows of want (one interval
 * a layer of e, axis `axis`, pax its table) that the worker lacks: what
 * sw_rowplan_messages would send for them.  Changes nothing; costs the rows
 * outside the intervals known to be held whole. */
uint64_t sw_rowplan_lacking(const sw_rowplan *p, const sw_encoding *e, int axis,
                            const sw_planes_axis *pax, const sw_rowspan *want);
/* Rows ahead of need: appends ROWS (as above) of the non-empty rows of axis
 * (fr->encs[axis], not the frame's) that the worker lacks, in index order,
 * at most `budget` bytes of them and no more than keeps what it holds
 * beyond the frame's rows within 3/4 of fr->cache (so that no DROP_ROWS
 * follows), stamped with the frame; fr->want and index are not used.  *added (may be NULL) gets the rows' bytes. */
int sw_rowplan_prefetch(sw_rowplan *p, const sw_rowplan_frame *fr, int axis, size_t budget,
                        sw_msgbuf *out, size_t *added, sw_diag *diag);

#endif
