/* sw_rowstore.h: the encoding rows a cluster worker holds for one axis.
 *
 * The rows arrive in ROWS messages and stay where they were decoded: each
 * row points into the body of the message that brought it, and the store
 * keeps those bodies.  A body is freed once none of its rows is held (they
 * were dropped, or sent again in a later body).  When the dead bytes of the
 * bodies still held pass a quarter of the live ones, the held rows are
 * copied into one body: after a drop, the store holds at most 1.25 times
 * its rows' bytes (sw_encoding_row_bytes, plus 12 bytes a row while in a
 * message's body).
 */
#ifndef SW_ROWSTORE_H
#define SW_ROWSTORE_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_error.h"
#include "sw_proto.h"

typedef struct sw__rowbody sw__rowbody;

typedef struct sw_rowstore {
  sw_encoding enc;      /* shape and rows (empty when not held); storage NULL */
  uint32_t *from;       /* per row: its body, while the row is held */
  sw__rowbody *bodies;
  size_t nbodies, cap;
  size_t held;          /* rows held */
  size_t live;          /* their bytes in the bodies */
  size_t bytes;         /* bytes of the bodies held: what the store costs */
} sw_rowstore;

/* An empty store of an axis: rows all empty.  The store must be zeroed or
 * cleared before. */
int sw_rowstore_init(sw_rowstore *s, const size_t dims[3], int axis, int depth,
                     sw_diag *diag);
/* Releases everything; the store is zeroed (accepts a zeroed store). */
void sw_rowstore_clear(sw_rowstore *s);
/* Takes m's rows (checked against the store's shape by the caller) and
 * its body (m->body becomes NULL). */
int sw_rowstore_add(sw_rowstore *s, sw_msg_rows *m, sw_diag *diag);
/* Empties the rows listed (those not held are ignored); frees bodies left
 * with no row, and compacts (above) when it can allocate. */
void sw_rowstore_drop(sw_rowstore *s, const uint32_t *index, uint32_t count);

#endif
