/* rowplan.c: the rows a worker holds, as the coordinator plans them, and
 * the ROWS and DROP_ROWS that keep them within a bound (see sw_rowplan.h). */
#include "sw_rowplan.h"

#include <stdlib.h>
#include <string.h>

#include "sw_partition.h"

void
sw_rowplan_forget(sw_rowplan *p)
{
  for (int a = 0; a < 3; a++) {
    free(p->has[a]);
    free(p->used[a]);
    free(p->live[a]);
    free(p->live_t[a]);
    free(p->whole[a]);
  }
  memset(p, 0, sizeof *p);
}

/* Every row's stamp written out (the live intervals' too), for the rare
 * passes over every row: drops. */
static void
sw__flush(sw_rowplan *p, const sw_rowplan_frame *fr)
{
  for (int a = 0; a < 3; a++) {
    if (p->has[a] == NULL)
      continue;
    const size_t nj = fr->encs[a]->n[1];
    for (size_t k = 0; k < fr->encs[a]->layers; k++) {
      const uint32_t t = p->live_t[a][k];
      for (long j = p->live[a][k].lo; j < p->live[a][k].hi; j++) {
        uint32_t *u = &p->used[a][k * nj + (size_t)j];
        *u = *u > t ? *u : t;
      }
    }
  }
}

/* Bytes of the rows held that no frame after stamp t needed. */
static size_t
sw__unused_since(const sw_rowplan *p, const sw_rowplan_frame *fr, uint32_t t)
{
  size_t b = 0;
  for (int a = 0; a < 3; a++) {
    if (p->has[a] == NULL)
      continue;
    const sw_encoding *e = fr->encs[a];
    for (size_t k = 0; k < e->nrows; k++)
      if (p->has[a][k] && p->used[a][k] <= t)
        b += sw_encoding_row_bytes(&e->rows[k], e->depth);
  }
  return b;
}

/* DROP_ROWS for the rows needed longest ago, until what is held beyond the
 * current frame's rows (spare) is at most keep. */
static int
sw__drop(sw_rowplan *p, const sw_rowplan_frame *fr, size_t spare, size_t keep, sw_msgbuf *out,
         sw_diag *diag)
{
  const size_t excess = spare - keep;
  sw__flush(p, fr);
  /* The oldest stamp t whose rows (needed last at t or before) cover the
   * excess: every row before t goes, then rows of t in order until it is
   * met.  Rows of the current stamp cover it all (spare is theirs). */
  uint32_t lo = 0, hi = fr->stamp - 1;
  while (lo < hi) {
    uint32_t mid = lo + (hi - lo) / 2;
    if (sw__unused_since(p, fr, mid) >= excess)
      hi = mid;
    else
      lo = mid + 1;
  }
  size_t dropped = lo > 0 ? sw__unused_since(p, fr, lo - 1) : 0;
  for (int a = 0; a < 3; a++) {
    if (p->has[a] == NULL)
      continue;
    const sw_encoding *e = fr->encs[a];
    uint32_t count = 0;
    for (size_t k = 0; k < e->nrows; k++) {
      uint32_t u = p->used[a][k];
      if (!p->has[a][k] || u > lo || (u == lo && dropped >= excess))
        continue;
      size_t b = sw_encoding_row_bytes(&e->rows[k], e->depth);
      if (u == lo)
        dropped += b;
      p->held -= b;
      p->has[a][k] = 0;
      fr->dropped[count++] = (uint32_t)k;
    }
    if (count > 0) {
      /* What is held whole is not known any more: found again as needed. */
      memset(p->whole[a], 0, fr->encs[a]->layers * sizeof *p->whole[a]);
      p->ahead[a] = 0;
      sw_msg_drop_rows m = { a, count, fr->dropped };
      int err = sw_proto_encode_drop_rows(out, fr->id, &m, diag);
      if (err)
        return err;
    }
  }
  return 0;
}

/* The record of axis's rows (nr of them), made when it has none. */
static int
sw__axis(sw_rowplan *p, int axis, const sw_encoding *e, sw_diag *diag)
{
  if (p->has[axis] != NULL)
    return 0;
  const size_t nr = e->nrows ? e->nrows : 1, nl = e->layers ? e->layers : 1;
  p->has[axis] = calloc(nr, 1);
  p->used[axis] = calloc(nr, sizeof *p->used[axis]);
  p->live[axis] = calloc(nl, sizeof *p->live[axis]);
  p->live_t[axis] = calloc(nl, sizeof *p->live_t[axis]);
  p->whole[axis] = calloc(nl, sizeof *p->whole[axis]);
  p->ahead[axis] = 0;
  if (!p->has[axis] || !p->used[axis] || !p->live[axis] || !p->live_t[axis] ||
      !p->whole[axis]) {
    free(p->has[axis]);
    free(p->used[axis]);
    free(p->live[axis]);
    free(p->live_t[axis]);
    free(p->whole[axis]);
    p->has[axis] = NULL;
    p->used[axis] = NULL;
    p->live[axis] = NULL;
    p->live_t[axis] = NULL;
    p->whole[axis] = NULL;
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  }
  return 0;
}

/* The frame's stamp: what it needs is counted afresh. */
static void
sw__stamp(sw_rowplan *p, uint32_t stamp)
{
  if (p->needed_frame != stamp) {
    p->needed_frame = stamp;
    p->needed = 0;
  }
}

/* ROWS for rows index[0 .. count) (index order), in messages of at most
 * SW_ROWPLAN_CHUNK bytes of rows each: the worker decodes each one as soon
 * as it has come, while the next are still on the link, instead of after
 * the whole frame's rows (a first frame's 13 MiB on bonsai). */
static int
sw__encode(const sw_rowplan_frame *fr, const sw_encoding *e, const uint32_t *index, size_t count,
           sw_msgbuf *out, sw_diag *diag)
{
  for (size_t i = 0; i < count;) {
    size_t n = 0, bytes = 0;
    while (i + n < count && (n == 0 || bytes < SW_ROWPLAN_CHUNK))
      bytes += sw_encoding_row_bytes(&e->rows[index[i + n++]], e->depth);
    int err = fr->z != NULL ? sw_proto_encode_rows_cached(out, fr->id, e, index + i, n, fr->shade,
                                                          fr->store, fr->z, diag)
                            : sw_proto_encode_rows(out, fr->id, e, index + i, n, fr->shade, 1, diag);
    if (err)
      return err;
    i += n;
    if (fr->emit != NULL && i < count) {
      const size_t before = out->n;
      if ((err = fr->emit(fr->emit_arg, fr->emit_id, out)) != 0)
        return sw_diag_set(diag, err, "cluster: cannot send rows as they are encoded");
      if (fr->emitted != NULL && out->n < before)
        *fr->emitted += before - out->n;
    }
  }
  return 0;
}

int
sw_rowplan_prefetch(sw_rowplan *p, const sw_rowplan_frame *fr, int axis, size_t budget,
                    sw_msgbuf *out, size_t *added, sw_diag *diag)
{
  if (added != NULL)
    *added = 0;
  const sw_encoding *e = fr->encs[axis];
  if (axis < 0 || axis > 2 || e == NULL)
    return 0;
  const size_t nr = e->nrows;
  int err = sw__axis(p, axis, e, diag);
  if (err)
    return err;
  sw__stamp(p, fr->stamp);
  /* Rows below the cursor are there (or empty): not looked at again. */
  size_t k0 = p->ahead[axis];
  while (k0 < nr && (p->has[axis][k0] || e->rows[k0].nruns == 0))
    k0++;
  p->ahead[axis] = k0;
  /* What it may hold beyond the frame's rows without a drop. */
  const size_t room = fr->cache / 4 * 3;
  size_t spare = p->held > p->needed ? p->held - p->needed : 0, bytes = 0, count = 0;
  uint32_t *index = NULL;
  size_t cap = 0;
  for (size_t k = k0; k < nr; k++) {
    if (p->has[axis][k] || e->rows[k].nruns == 0)
      continue;
    size_t b = sw_encoding_row_bytes(&e->rows[k], e->depth);
    if (bytes + b > budget || spare + b > room)
      break;
    if (sw_grow((void **)&index, &cap, count + 1, sizeof *index)) {
      free(index);
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    }
    index[count++] = (uint32_t)k;
    bytes += b;
    spare += b;
  }
  if (count > 0) {
    err = sw__encode(fr, e, index, count, out, diag);
    if (err == 0) {
      for (size_t i = 0; i < count; i++) {
        p->has[axis][index[i]] = 1;
        p->used[axis][index[i]] = fr->stamp;
      }
      p->held += bytes;
      if (added != NULL)
        *added = bytes;
    }
  }
  free(index);
  return err;
}

/* Rows [a, b) of layer k (axis fr->axis) are needed by the frame of
 * fr->stamp: their stamp, and the bytes the frame needs, counting each row
 * once a frame. */
static void
sw__use(sw_rowplan *p, const sw_rowplan_frame *fr, size_t k, long a, long b)
{
  const int axis = fr->axis;
  const sw_encoding *e = fr->encs[axis];
  const size_t nj = e->n[1];
  const uint32_t t = fr->stamp;
  sw_rowspan *lv = &p->live[axis][k];
  uint32_t *lt = &p->live_t[axis][k];
  if (*lt < t) {
    /* The layer's first interval of this frame: the rows leaving the last
     * one keep its stamp, those inside this one get t without a write. */
    const long leave[2][2] = { { lv->lo, lv->hi < a ? lv->hi : a },
                               { lv->lo > b ? lv->lo : b, lv->hi } };
    for (int q = 0; q < 2; q++)
      for (long j = leave[q][0]; j < leave[q][1]; j++) {
        uint32_t *u = &p->used[axis][k * nj + (size_t)j];
        *u = *u > *lt ? *u : *lt;
      }
    *lv = (sw_rowspan){ (int32_t)a, (int32_t)b };
    *lt = t;
    p->needed += sw_planes_bytes(fr->pax, k, a, b);
    return;
  }
  /* Another interval of the same frame (or of an older one, re-planned):
   * only its rows outside the live interval are looked at, one by one. */
  const int same = *lt == t, touch = same && a <= lv->hi && b >= lv->lo;
  for (long j = a; j < b; j++) {
    if (same && j >= lv->lo && j < lv->hi)
      continue;
    uint32_t *u = &p->used[axis][k * nj + (size_t)j];
    if (*u == t)
      continue;
    if (*u < t)
      *u = t;
    if (e->rows[k * nj + (size_t)j].nruns != 0)
      p->needed += sw_encoding_row_bytes(&e->rows[k * nj + (size_t)j], e->depth);
  }
  if (touch) {
    lv->lo = a < lv->lo ? (int32_t)a : lv->lo;
    lv->hi = b > lv->hi ? (int32_t)b : lv->hi;
  }
}

/* Appends to fr->index the non-empty rows of [a, b) of layer k the worker
 * lacks (marking them held) and returns their bytes: only the rows outside
 * the interval known to be held whole are looked at. */
static size_t
sw__lacks(sw_rowplan *p, const sw_rowplan_frame *fr, size_t k, long a, long b, size_t *count)
{
  const int axis = fr->axis;
  const sw_encoding *e = fr->encs[axis];
  const size_t nj = e->n[1];
  sw_rowspan *h = &p->whole[axis][k];
  const int known = h->hi > h->lo;
  /* [a, b) less the whole interval: below it and above it. */
  long piece[2][2] = { { a, b }, { b, b } };
  if (known) {
    piece[0][1] = h->lo < b ? h->lo : b;
    piece[1][0] = h->hi > a ? h->hi : a;
  }
  size_t adding = 0;
  for (int q = 0; q < 2; q++)
    for (long j = piece[q][0]; j < piece[q][1]; j++) {
      const size_t row = k * nj + (size_t)j;
      if (p->has[axis][row] || e->rows[row].nruns == 0)
        continue;
      p->has[axis][row] = 1;
      fr->index[(*count)++] = (uint32_t)row;
      adding += sw_encoding_row_bytes(&e->rows[row], e->depth);
    }
  /* [a, b) is held whole now, and with it what it touches. */
  if (known && a <= h->hi && b >= h->lo) {
    h->lo = a < h->lo ? (int32_t)a : h->lo;
    h->hi = b > h->hi ? (int32_t)b : h->hi;
  } else {
    *h = (sw_rowspan){ (int32_t)a, (int32_t)b };
  }
  return adding;
}

uint64_t
sw_rowplan_lacking(const sw_rowplan *p, const sw_encoding *e, int axis, const sw_planes_axis *pax,
                   const sw_rowspan *want)
{
  const size_t L = e->layers, nj = e->n[1];
  uint64_t bytes = 0;
  for (size_t k = 0; k < L; k++) {
    long a = want[k].lo < 0 ? 0 : want[k].lo, b = want[k].hi > (long)nj ? (long)nj : want[k].hi;
    if (b <= a)
      continue;
    if (p->has[axis] == NULL) {
      bytes += sw_planes_bytes(pax, k, a, b);
      continue;
    }
    /* As sw__lacks: only the rows outside the interval held whole. */
    const sw_rowspan *h = &p->whole[axis][k];
    long piece[2][2] = { { a, b }, { b, b } };
    if (h->hi > h->lo) {
      piece[0][1] = h->lo < b ? h->lo : b;
      piece[1][0] = h->hi > a ? h->hi : a;
    }
    for (int q = 0; q < 2; q++)
      for (long j = piece[q][0]; j < piece[q][1]; j++)
        if (!p->has[axis][k * nj + (size_t)j])
          bytes += sw_planes_bytes(pax, k, j, j + 1);
  }
  return bytes;
}

static int
sw__cmp_u32(const void *x, const void *y)
{
  uint32_t a = *(const uint32_t *)x, b = *(const uint32_t *)y;
  return (a > b) - (a < b);
}

int
sw_rowplan_messages(sw_rowplan *p, const sw_rowplan_frame *fr, sw_msgbuf *out, sw_diag *diag)
{
  const int axis = fr->axis;
  const sw_encoding *e = fr->encs[axis];
  int err = sw__axis(p, axis, e, diag);
  if (err)
    return err;
  sw__stamp(p, fr->stamp);
  const size_t L = e->layers, nj = e->n[1];
  size_t count = 0, adding = 0;
  for (size_t s = 0; s < fr->nwant; s++)
    for (size_t k = 0; k < L; k++) {
      const sw_rowspan *w = &fr->want[s * L + k];
      long a = w->lo < 0 ? 0 : w->lo, b = w->hi > (long)nj ? (long)nj : w->hi;
      if (b <= a)
        continue;
      sw__use(p, fr, k, a, b);
      adding += sw__lacks(p, fr, k, a, b, &count);
    }
  /* Several strips' rows: the ROWS lists them in index order all the same. */
  if (fr->nwant > 1 && count > 1)
    qsort(fr->index, count, sizeof *fr->index, sw__cmp_u32);
  /* What it would cache. */
  const size_t spare = p->held + adding > p->needed ? p->held + adding - p->needed : 0;
  if (spare > fr->cache && (err = sw__drop(p, fr, spare, fr->cache / 4 * 3, out, diag)) != 0)
    return err;
  if (count == 0)
    return 0;
  err = sw__encode(fr, e, fr->index, count, out, diag);
  if (err)
    return err;   /* the caller drops the worker, and this record with it */
  p->held += adding;
  return 0;
}
