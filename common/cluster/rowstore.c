/* rowstore.c: a cluster worker's rows of one axis, in the bodies of the
 * ROWS messages that brought them (see sw_rowstore.h). */
#include "sw_rowstore.h"

#include <stdlib.h>
#include <string.h>

/* A ROWS body holds a 12-byte header (index, nruns, ncols) before each
 * row's arrays; a compacted body holds the arrays alone. */
#define SW__WIRE_HEADER 12

struct sw__rowbody {
  void *p;              /* NULL: a free slot */
  size_t len;
  size_t live;          /* bytes of its held rows, their headers included */
  size_t header;        /* bytes before each row: SW__WIRE_HEADER, or 0 */
};

int
sw_rowstore_init(sw_rowstore *s, const size_t dims[3], int axis, int depth, sw_diag *diag)
{
  sw_encoding_shape(&s->enc, dims, axis, depth);
  s->enc.rows = calloc(s->enc.nrows, sizeof *s->enc.rows);
  s->from = calloc(s->enc.nrows, sizeof *s->from);
  if (s->enc.rows == NULL || s->from == NULL) {
    sw_rowstore_clear(s);
    return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory for %zu rows", s->enc.nrows);
  }
  return 0;
}

void
sw_rowstore_clear(sw_rowstore *s)
{
  for (size_t i = 0; i < s->nbodies; i++)
    free(s->bodies[i].p);
  free(s->bodies);
  free(s->enc.rows);
  free(s->from);
  memset(s, 0, sizeof *s);
}

static void
sw__body_free(sw_rowstore *s, sw__rowbody *b)
{
  free(b->p);
  s->bytes -= b->len;
  *b = (sw__rowbody){ NULL, 0, 0, 0 };
}

/* Row k is no longer held: its body goes with its last row. */
static void
sw__release(sw_rowstore *s, size_t k)
{
  sw_enc_row *r = &s->enc.rows[k];
  if (r->nruns == 0)
    return;
  sw__rowbody *b = &s->bodies[s->from[k]];
  size_t n = b->header + sw_encoding_row_bytes(r, s->enc.depth);
  b->live -= n;
  s->live -= n;
  s->held--;
  memset(r, 0, sizeof *r);
  if (b->live == 0)
    sw__body_free(s, b);
}

int
sw_rowstore_add(sw_rowstore *s, sw_msg_rows *m, sw_diag *diag)
{
  size_t slot = 0;
  while (slot < s->nbodies && s->bodies[slot].p != NULL)
    slot++;
  if (slot == s->nbodies) {
    if (s->nbodies == s->cap &&
        sw_grow((void **)&s->bodies, &s->cap, s->cap ? 2 * s->cap : 16, sizeof *s->bodies))
      return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory");
    s->nbodies++;
  }
  sw__rowbody *b = &s->bodies[slot];
  *b = (sw__rowbody){ m->body, m->body_len, 0, SW__WIRE_HEADER };
  s->bytes += m->body_len;
  m->body = NULL;
  for (uint32_t i = 0; i < m->count; i++) {
    size_t k = m->index[i];
    sw__release(s, k);
    if (m->rows[i].nruns == 0)
      continue;
    s->enc.rows[k] = m->rows[i];
    s->from[k] = (uint32_t)slot;
    size_t n = SW__WIRE_HEADER + sw_encoding_row_bytes(&m->rows[i], s->enc.depth);
    b->live += n;
    s->live += n;
    s->held++;
  }
  if (b->live == 0)   /* only empty rows */
    sw__body_free(s, b);
  return 0;
}

/* Copies n elements of size elem from *src to *dst, points *src at the copy. */
static void
sw__move(uint8_t **dst, const void **src, size_t n, size_t elem)
{
  if (*src == NULL)
    return;
  memcpy(*dst, *src, n * elem);
  *src = *dst;
  *dst += n * elem;
}

/* Every held row into one body, without headers (runs, codes, gradient codes:
 * each a multiple of 4 bytes, so every array stays aligned). */
static void
sw__compact(sw_rowstore *s)
{
  size_t len = 0;
  for (size_t k = 0; k < s->enc.nrows; k++)
    len += sw_encoding_row_bytes(&s->enc.rows[k], s->enc.depth);
  uint8_t *p = malloc(len), *q = p;
  if (p == NULL)
    return;   /* the bodies stay as they are */
  const size_t cw = 2 * (size_t)s->enc.depth;
  for (size_t k = 0; k < s->enc.nrows; k++) {
    sw_enc_row *r = &s->enc.rows[k];
    if (r->nruns == 0)
      continue;
    sw__move(&q, (const void **)&r->runs, r->nruns, sizeof *r->runs);
    sw__move(&q, (const void **)&r->codes, r->ncols * cw, sizeof *r->codes);
    sw__move(&q, (const void **)&r->norm, r->ncols * cw, sizeof *r->norm);
    sw__move(&q, (const void **)&r->glen, (r->ncols * cw + 3) & ~(size_t)3, 1);   /* padded */
    s->from[k] = 0;
  }
  for (size_t i = 0; i < s->nbodies; i++)
    free(s->bodies[i].p);
  s->bodies[0] = (sw__rowbody){ p, len, len, 0 };
  s->nbodies = 1;
  s->bytes = s->live = len;
}

void
sw_rowstore_drop(sw_rowstore *s, const uint32_t *index, uint32_t count)
{
  if (s->enc.rows == NULL)
    return;
  for (uint32_t i = 0; i < count; i++)
    if (index[i] < s->enc.nrows)
      sw__release(s, index[i]);
  if (s->held > 0 && s->bytes - s->live > s->live / 4)
    sw__compact(s);
}
