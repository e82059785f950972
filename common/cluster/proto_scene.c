/* proto_scene.c: the messages that give a worker its data (sw_proto_scene.h):
 * SCENE (the volume's shape, the classifier, the render settings), ROWS
 * (encoding rows in a zlib body) and DROP_ROWS. */
#include "sw_proto_scene.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sw_le.h"
#include "sw_mip.h"
#include "sw_rd.h"
#include "sw_rowz.h"
#include "sw_zbody.h"

#include <zlib.h>

/* ---- SCENE ----------------------------------------------------------------- */

/* The projection mode's trailer: a tag, so that a stray length cannot pass
 * for it, and the mode. */
#define SW__SCENE_MODE_TAG 0x4d4f4445u
#define SW__SCENE_MODE_BYTES 8u

void
sw_proto_scene_set_classifier(sw_msg_scene *m, const sw_classifier *c)
{
  m->channels = c->channels;
  m->bins = (uint32_t)c->bins;
  m->vmin = c->vmin;
  m->qscale = c->qscale;
  m->qmax = c->qmax;
  m->tscale = c->tscale;
  m->alpha = c->alpha;
  m->color = c->color;
}

/* The scene's scalar checks, shared by the encoder and the decoder. */
static int
sw__scene_check(const sw_msg_scene *m, sw_diag *diag)
{
  uint64_t voxels = 1;
  for (int a = 0; a < 3; a++) {
    if (m->dims[a] < 1 || m->dims[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: SCENE dimension %d is %lu (1..%d)", a,
                         (unsigned long)m->dims[a], SW_PROTO_MAX_DIM);
    voxels *= m->dims[a];
    if (!(isfinite(m->spacing[a]) && m->spacing[a] > 0))
      return sw_diag_set(diag, SW_ERANGE, "proto: SCENE spacing %d is %g", a, m->spacing[a]);
  }
  if (voxels > ((uint64_t)1 << 32))
    return sw_diag_set(diag, SW_ETOOBIG, "proto: SCENE of %llu voxels",
                       (unsigned long long)voxels);
  if (m->type <= SW_TYPE_UNKNOWN || m->type >= SW_TYPE_LAST)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE scalar type %d", (int)m->type);
  if (m->channels != 1 && m->channels != 3)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE with %d channels", m->channels);
  if (m->qmax > 65535)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE qmax %lu", (unsigned long)m->qmax);
  if (m->bins < 1 || m->bins > SW_CLASSIFY_MAX_BINS || (m->qmax == 0) != (m->bins == 1))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE with %lu bins for qmax %lu",
                       (unsigned long)m->bins, (unsigned long)m->qmax);
  float ts = m->qmax ? (float)((double)(m->bins - 1) / m->qmax) : 0.0f;
  if (sw_le_f32_bits(ts) != sw_le_f32_bits(m->tscale))
    return sw_diag_set(diag, SW_EPARSE, "proto: SCENE tscale %.9g, bins and qmax give %.9g",
                       (double)m->tscale, (double)ts);
  if (!isfinite(m->vmin) || !(isfinite(m->qscale) && m->qscale > 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE vmin %g, qscale %g", m->vmin, m->qscale);
  if ((m->shade != 0 && m->shade != 1) || (m->depth != 1 && m->depth != 2))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE shade %d, depth %d", m->shade, m->depth);
  if (m->substeps < 1 || m->substeps > 256)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE substeps %d (1..256)", m->substeps);
  if (!(m->stop_alpha > 0 && m->stop_alpha <= 1))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE stop_alpha %g outside (0, 1]",
                       m->stop_alpha);
  if (!(m->supersample >= 1 && m->supersample <= 64))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE supersample %g outside [1, 64]",
                       m->supersample);
  if (m->mode < 0 || m->mode >= SW_MODE_LAST || (m->mode != SW_MODE_COMPOSITE && m->shade))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE mode %d%s", m->mode,
                       m->mode > 0 && m->mode < SW_MODE_LAST ? " with shading" : "");
  return 0;
}

/* The clip planes' checks, shared by the encoder and the decoder. */
static int
sw__scene_clip_check(const sw_msg_scene *m, sw_diag *diag)
{
  if (m->nclip < 0 || m->nclip > SW_CLIP_MAX)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE with %d clip planes (0..%d)", m->nclip,
                       SW_CLIP_MAX);
  for (int i = 0; i < m->nclip; i++) {
    const double *c = m->clip[i];
    if (!isfinite(c[0]) || !isfinite(c[1]) || !isfinite(c[2]) || !isfinite(c[3]) ||
        (c[0] == 0.0 && c[1] == 0.0 && c[2] == 0.0))
      return sw_diag_set(diag, SW_ERANGE,
                         "proto: SCENE clip plane %d (%g, %g, %g, %g) is not finite or has no "
                         "normal", i, c[0], c[1], c[2], c[3]);
  }
  return 0;
}

int
sw_proto_encode_scene(sw_msgbuf *b, uint32_t id, const sw_msg_scene *m, sw_diag *diag)
{
  int err = sw__scene_check(m, diag);
  if (err == 0)
    err = sw__scene_clip_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_SCENE, id);
  if (err)
    return sw_diag_set(diag, err, "proto: SCENE: %s", sw_strerror(err));
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_u32(b, m->dims[a]);
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_f64(b, m->spacing[a]);
  sw_msgbuf_put_u8(b, (uint8_t)m->type);
  sw_msgbuf_put_u8(b, (uint8_t)m->channels);
  sw_msgbuf_put_u8(b, (uint8_t)m->shade);
  sw_msgbuf_put_u8(b, (uint8_t)m->depth);
  sw_msgbuf_put_u16(b, (uint16_t)m->substeps);
  sw_msgbuf_put_u32(b, m->bins);
  sw_msgbuf_put_u32(b, m->qmax);
  sw_msgbuf_put_f32(b, m->tscale);
  sw_msgbuf_put_f64(b, m->vmin);
  sw_msgbuf_put_f64(b, m->qscale);
  sw_msgbuf_put_f64(b, m->stop_alpha);
  sw_msgbuf_put_f64(b, m->supersample);
  sw_msgbuf_reserve(b, (size_t)m->bins * (8 + 4 * (size_t)m->channels));
  for (uint32_t i = 0; i < m->bins; i++)
    sw_msgbuf_put_f64(b, m->alpha[i]);
  for (size_t i = 0; i < (size_t)m->bins * (size_t)m->channels; i++)
    sw_msgbuf_put_f32(b, m->color[i]);
  if (m->rotated)
    for (int i = 0; i < 9; i++)
      sw_msgbuf_put_f64(b, m->rot[i / 3][i % 3]);
  if (m->cropped) {
    for (int a = 0; a < 3; a++)
      sw_msgbuf_put_f64(b, m->crop_centre[a]);
    sw_msgbuf_put_f64(b, m->crop_diag);
  }
  if (m->mode != SW_MODE_COMPOSITE) {
    sw_msgbuf_put_u32(b, SW__SCENE_MODE_TAG);
    sw_msgbuf_put_u32(b, (uint32_t)m->mode);
  }
  if (m->nclip > 0) {
    for (int i = 0; i < m->nclip; i++)
      for (int c = 0; c < 4; c++)
        sw_msgbuf_put_f64(b, m->clip[i][c]);
    sw_msgbuf_put_u32(b, (uint32_t)m->nclip);
  }
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_scene_free(sw_msg_scene *m)
{
  free(m->alpha);
  free(m->color);
  m->alpha = NULL;
  m->color = NULL;
}

int
sw_proto_decode_scene(sw_msg_scene *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t type, channels, shade, depth;
  uint16_t substeps;
  for (int a = 0; a < 3; a++)
    sw_rd_get_u32(&r, &out->dims[a]);
  for (int a = 0; a < 3; a++)
    sw_rd_get_f64(&r, &out->spacing[a]);
  sw_rd_get_u8(&r, &type);
  sw_rd_get_u8(&r, &channels);
  sw_rd_get_u8(&r, &shade);
  sw_rd_get_u8(&r, &depth);
  sw_rd_get_u16(&r, &substeps);
  sw_rd_get_u32(&r, &out->bins);
  sw_rd_get_u32(&r, &out->qmax);
  sw_rd_get_f32(&r, &out->tscale);
  sw_rd_get_f64(&r, &out->vmin);
  sw_rd_get_f64(&r, &out->qscale);
  sw_rd_get_f64(&r, &out->stop_alpha);
  sw_rd_get_f64(&r, &out->supersample);
  if (r.err)
    return sw_rd_end(&r, "SCENE", diag);
  out->type = (sw_scalar_type)type;
  out->channels = channels;
  out->shade = shade;
  out->depth = depth;
  out->substeps = substeps;
  int err = sw__scene_check(out, diag);
  if (err)
    return err;
  size_t tables = (size_t)out->bins * (8 + 4 * (size_t)out->channels);
  /* A rotated scene's 9 doubles follow the tables, then a crop's 4, then
   * a projection's mode, then clip planes ended by their count (the only
   * block that is not a whole number of doubles): the lengths tell which
   * are there. */
  size_t extra = sw_rd_left(&r) >= tables ? sw_rd_left(&r) - tables : 0;
  size_t clip_bytes = 0;
  if (extra % 8 == 4) {
    uint32_t nc = sw_le_ld32(p + n - 4);
    if (nc < 1 || nc > SW_CLIP_MAX || 4 + 32 * (size_t)nc > extra)
      return sw_diag_set(diag, SW_EPARSE, "proto: SCENE ends in a count of %lu clip planes "
                         "(1..%d) in %zu bytes", (unsigned long)nc, SW_CLIP_MAX, extra);
    out->nclip = (int)nc;
    clip_bytes = 4 + 32 * (size_t)nc;
    extra -= clip_bytes;
  }
  const int has_mode = extra == 8 || extra == 40 || extra == 80 || extra == 112;
  extra -= has_mode ? SW__SCENE_MODE_BYTES : 0;
  out->rotated = extra == 72 || extra == 104;
  out->cropped = extra == 32 || extra == 104;
  if (sw_rd_left(&r) != tables + (out->rotated ? 72u : 0u) + (out->cropped ? 32u : 0u) +
                        (has_mode ? SW__SCENE_MODE_BYTES : 0u) + clip_bytes)
    return sw_diag_set(diag, sw_rd_left(&r) < tables ? SW_ETRUNC : SW_EPARSE,
                       "proto: SCENE has %zu table bytes, %lu bins need %zu", sw_rd_left(&r),
                       (unsigned long)out->bins, tables);
  out->alpha = malloc((size_t)out->bins * sizeof *out->alpha);
  out->color = malloc((size_t)out->bins * (size_t)out->channels * sizeof *out->color);
  if (out->alpha == NULL || out->color == NULL) {
    sw_proto_scene_free(out);
    return sw_diag_set(diag, SW_ENOMEM, "proto: SCENE: out of memory");
  }
  for (uint32_t i = 0; i < out->bins; i++) {
    sw_rd_get_f64(&r, &out->alpha[i]);
    if (!(out->alpha[i] >= 0 && out->alpha[i] <= 1)) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SCENE alpha[%lu] = %g", (unsigned long)i,
                        out->alpha[i]);
      goto fail;
    }
  }
  for (size_t i = 0; i < (size_t)out->bins * (size_t)out->channels; i++) {
    sw_rd_get_f32(&r, &out->color[i]);
    if (!(out->color[i] >= 0 && out->color[i] <= 1)) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SCENE color[%zu] = %g", i,
                        (double)out->color[i]);
      goto fail;
    }
  }
  if (out->rotated)
    for (int i = 0; i < 9; i++)
      sw_rd_get_f64(&r, &out->rot[i / 3][i % 3]);
  if (out->cropped) {
    for (int a = 0; a < 3; a++)
      sw_rd_get_f64(&r, &out->crop_centre[a]);
    sw_rd_get_f64(&r, &out->crop_diag);
    if (!isfinite(out->crop_centre[0]) || !isfinite(out->crop_centre[1]) ||
        !isfinite(out->crop_centre[2]) || !(out->crop_diag > 0 && isfinite(out->crop_diag))) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SCENE crop placement is not finite");
      goto fail;
    }
  }
  if (has_mode) {
    uint32_t tag, mode;
    sw_rd_get_u32(&r, &tag);
    sw_rd_get_u32(&r, &mode);
    /* Composite is never sent: a trailer naming it is not ours. */
    if (tag != SW__SCENE_MODE_TAG || mode == SW_MODE_COMPOSITE || mode >= SW_MODE_LAST) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: SCENE mode trailer (tag 0x%08lx, mode %lu) "
                        "is not a projection mode", (unsigned long)tag, (unsigned long)mode);
      goto fail;
    }
    out->mode = (int)mode;
    if ((err = sw__scene_check(out, diag)) != 0)
      goto fail;
  }
  if (out->nclip > 0) {
    uint32_t nc;
    for (int i = 0; i < out->nclip; i++)
      for (int c = 0; c < 4; c++)
        sw_rd_get_f64(&r, &out->clip[i][c]);
    sw_rd_get_u32(&r, &nc);   /* the count, read from the end above */
    (void)nc;
    if ((err = sw__scene_clip_check(out, diag)) != 0)
      goto fail;
  }
  err = sw_rd_end(&r, "SCENE", diag);
  if (err)
    goto fail;
  return 0;
fail:
  sw_proto_scene_free(out);
  return err;
}

int
sw_proto_scene_classifier(sw_classifier *c, const sw_msg_scene *m, sw_diag *diag)
{
  memset(c, 0, sizeof *c);
  int err = sw__scene_check(m, diag);
  if (err)
    return err;
  if (m->alpha == NULL || m->color == NULL)
    return sw_diag_set(diag, SW_EINVAL, "proto: scene without tables");
  size_t bins = m->bins;
  c->channels = m->channels;
  c->bins = bins;
  c->vmin = m->vmin;
  c->qscale = m->qscale;
  c->qmax = m->qmax;
  c->tscale = m->tscale;
  c->alpha = malloc(bins * sizeof *c->alpha);
  c->color = malloc(bins * (size_t)c->channels * sizeof *c->color);
  if (!c->alpha || !c->color) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "proto: out of memory for %zu bins", bins);
  }
  memcpy(c->alpha, m->alpha, bins * sizeof *c->alpha);
  memcpy(c->color, m->color, bins * (size_t)c->channels * sizeof *c->color);
  return sw_classifier_finish(c, diag);
}

/* ---- ROWS ------------------------------------------------------------------ */

uint64_t
sw_proto_rows_nrows(const uint32_t n[3], int depth)
{
  if (n[2] < 2 || (depth != 1 && depth != 2))
    return 0;
  return (uint64_t)n[1] * (depth == 1 ? n[2] : n[2] - 1u);
}

/* Largest raw row for rows of n[0] cells: nruns <= n[0] runs of length >= 1
 * and ncols = sum(len + 1) <= 2 * n[0] columns. */
/* Bytes of a row's gradient codes: u16 directions, then u8 lengths padded
 * with zeros to a multiple of 4. */
static uint64_t
sw__grad_raw(uint64_t ncols, int depth)
{
  uint64_t n = ncols * 2u * (uint64_t)depth;
  return 2 * n + ((n + 3) & ~(uint64_t)3);
}

static uint64_t
sw__row_max(uint32_t ni, int depth, int grad)
{
  return 12 + 8 * (uint64_t)ni + 2 * (uint64_t)ni * 4u * (uint64_t)depth +
         (grad ? sw__grad_raw(2 * (uint64_t)ni, depth) : 0);
}

size_t
sw_proto_row_raw(const sw_enc_row *row, int depth, int grad)
{
  return 12 + 8 * (size_t)row->nruns + (size_t)row->ncols * 4u * (size_t)depth +
         (grad ? (size_t)sw__grad_raw(row->ncols, depth) : 0);
}

/* Checks the rows, begins the ROWS message and writes its fields up to the
 * compressed body; *raw: the body's inflated size. */
static int
sw__rows_begin(sw_msgbuf *b, uint32_t id, const sw_encoding *e, const uint32_t *index,
               size_t count, int with_grad, size_t *raw_out, sw_diag *diag)
{
  if (e->axis < 0 || e->axis > 2 || (e->depth != 1 && e->depth != 2))
    return sw_diag_set(diag, SW_EINVAL, "proto: ROWS of an encoding with axis %d, depth %d",
                       e->axis, e->depth);
  uint32_t n[3];
  for (int a = 0; a < 3; a++) {
    if (e->n[a] < 2 || e->n[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: ROWS n[%d] = %zu", a, e->n[a]);
    n[a] = (uint32_t)e->n[a];
  }
  if (count > UINT32_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %zu ROWS", count);
  size_t raw = 0;
  for (size_t i = 0; i < count; i++) {
    if (index[i] >= e->nrows || (i > 0 && index[i] <= index[i - 1]))
      return sw_diag_set(diag, SW_EINVAL,
                         "proto: ROWS index %lu out of range or not increasing",
                         (unsigned long)index[i]);
    const sw_enc_row *row = &e->rows[index[i]];
    if (with_grad && row->ncols && (row->norm == NULL || row->glen == NULL))
      return sw_diag_set(diag, SW_EINVAL, "proto: ROWS row %lu has no gradient codes",
                         (unsigned long)index[i]);
    if (sw_size_add(&raw, raw, sw_proto_row_raw(row, e->depth, with_grad)))
      return sw_diag_set(diag, SW_ETOOBIG, "proto: ROWS too large");
  }
  if (raw > SW_PROTO_MAX_RAW || raw > UINT32_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: ROWS body of %zu bytes; send fewer rows", raw);

  int err = sw_msgbuf_begin(b, SW_MSG_ROWS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: ROWS: %s", sw_strerror(err));
  sw_msgbuf_put_u8(b, (uint8_t)e->axis);
  sw_msgbuf_put_u8(b, (uint8_t)e->depth);
  sw_msgbuf_put_u8(b, (uint8_t)(with_grad != 0));
  sw_msgbuf_put_u8(b, 0);
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_u32(b, n[a]);
  sw_msgbuf_put_u32(b, (uint32_t)count);
  sw_msgbuf_put_u32(b, (uint32_t)raw);
  *raw_out = raw;
  if (b->err) {
    int e2 = sw_msgbuf_finish(b, diag);
    return e2 ? e2 : SW_ENOMEM;
  }
  return 0;
}

/* One of a row's regions on the wire, column by column with its 2 * depth
 * sides side by side (the interleaved form the wire keeps, whatever the
 * row's own layout, sw_classify.h): which 0 the codes, 1 the gradient
 * directions (both little-endian u16), 2 the gradient lengths (u8,
 * unpadded).  Into p, or appended to w when p is NULL. */
static void
sw__row_region(uint8_t *p, sw_zbody *w, const sw_enc_row *row, int depth, int which)
{
  const size_t cw = 2 * (size_t)depth, esz = which == 2 ? 1 : 2;
  const uint16_t *v16 = which == 0 ? row->codes : row->norm;
  size_t colx = 0;
  for (uint32_t r = 0; r < row->nruns; r++) {
    size_t ix[4];
    for (int side = 0; side < (int)cw; side++)
      ix[side] = sw_enc_side(row, r, colx, side, depth);
    for (size_t x = 0; x <= row->runs[r].len; x++) {
      uint8_t *q = p != NULL ? p : sw_zbody_room(w, cw * esz);
      if (q == NULL)
        return;   /* w->err is set */
      for (size_t side = 0; side < cw; side++) {
        if (which == 2)
          q[side] = row->glen[ix[side] + x];
        else
          sw_le_st16(q + 2 * side, v16[ix[side] + x]);
      }
      if (p != NULL)
        p += cw * esz;
    }
    colx += row->runs[r].len + 1;
  }
}

void
sw_proto_row_put(uint8_t *p, uint32_t index, const sw_enc_row *row, int depth, int with_grad)
{
  const size_t cw = 2 * (size_t)depth;
  sw_le_st32(p, index);
  sw_le_st32(p + 4, row->nruns);
  sw_le_st32(p + 8, row->ncols);
  p += 12;
  for (uint32_t k = 0; k < row->nruns; k++, p += 8) {
    sw_le_st32(p, row->runs[k].start);
    sw_le_st32(p + 4, row->runs[k].len);
  }
  sw__row_region(p, NULL, row, depth, 0);
  p += 2 * (size_t)row->ncols * cw;
  if (with_grad && row->ncols > 0) {
    /* As sw_proto_encode_rows writes them: directions, then lengths padded
     * with zeros to a multiple of 4 (sw__grad_raw). */
    const size_t ng = (size_t)row->ncols * cw;
    sw__row_region(p, NULL, row, depth, 1);
    p += 2 * ng;
    const size_t pad = ((ng + 3) & ~(size_t)3) - ng;
    sw__row_region(p, NULL, row, depth, 2);
    memset(p + ng, 0, pad);
  }
}

int
sw_proto_encode_rows(sw_msgbuf *b, uint32_t id, const sw_encoding *e, const uint32_t *index,
                     size_t count, int with_grad, int level, sw_diag *diag)
{
  size_t raw;
  int err = sw__rows_begin(b, id, e, index, count, with_grad, &raw, diag);
  if (err)
    return err;
  const int cw = 2 * e->depth;
  sw_zbody w;
  /* A ROWS body is always a zlib stream (raw is STRIP's and BAND's). */
  if (sw_zbody_init(&w, b, level == SW_PROTO_LEVEL_RAW ? -3 : level)) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, w.err, "proto: ROWS: zlib level %d", level);
  }
  for (size_t i = 0; i < count && !w.err; i++) {
    const sw_enc_row *row = &e->rows[index[i]];
    sw_zbody_u32(&w, index[i]);
    sw_zbody_u32(&w, row->nruns);
    sw_zbody_u32(&w, row->ncols);
    for (uint32_t k = 0; k < row->nruns; k++) {
      sw_zbody_u32(&w, row->runs[k].start);
      sw_zbody_u32(&w, row->runs[k].len);
    }
    sw__row_region(NULL, &w, row, e->depth, 0);
    if (with_grad && row->ncols > 0) {
      const size_t ng = (size_t)row->ncols * (size_t)cw;
      sw__row_region(NULL, &w, row, e->depth, 1);
      sw__row_region(NULL, &w, row, e->depth, 2);
      const size_t pad = ((ng + 3) & ~(size_t)3) - ng;
      uint8_t *p = pad ? sw_zbody_room(&w, pad) : NULL;
      if (p)
        memset(p, 0, pad);
    }
  }
  sw_zbody_finish(&w);
  return sw_msgbuf_finish(b, diag);
}

/* ---- ROWS from rows deflated once (sw_rowz.h) ---- */

/* Bytes p[0..n) as stored deflate blocks (not final), byte-aligned as the
 * rows' blocks are: what a link faster than the compressor is sent. */
static void
sw__put_stored(sw_msgbuf *b, const uint8_t *p, size_t n)
{
  while (n > 0) {
    uint16_t k = n < 65535 ? (uint16_t)n : 65535;
    sw_msgbuf_put_u8(b, 0x00);   /* BFINAL 0, BTYPE 00, then to the byte */
    sw_msgbuf_put_u16(b, k);     /* LEN, NLEN: little-endian, as the wire */
    sw_msgbuf_put_u16(b, (uint16_t)~k);
    sw_msgbuf_put_bytes(b, p, k);
    p += k;
    n -= k;
  }
}

int
sw_proto_encode_rows_cached(sw_msgbuf *b, uint32_t id, const sw_encoding *e,
                            const uint32_t *index, size_t count, int with_grad, int store,
                            sw_rowz *c, sw_diag *diag)
{
  size_t raw;
  int err = sw__rows_begin(b, id, e, index, count, with_grad, &raw, diag);
  if (err)
    return err;
  /* Rows not deflated yet: all of them now, over the threads, unless
   * they go stored. */
  if (!store && (err = sw_rowz_prepare(c, e, index, count, with_grad)) != 0) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, err, "proto: ROWS: deflating %zu rows failed", count);
  }
  const sw_rowz_row *rows = sw_rowz_rows(c, e, with_grad);
  /* The body's exact size, reserved at once: a ROWS message of a whole
   * axis is tens of MB, which growing by doubling would copy. */
  size_t body = 2 + 2 + 4;
  for (size_t i = 0; i < count; i++) {
    const sw_rowz_row *r = rows != NULL ? &rows[index[i]] : NULL;
    size_t rn = sw_proto_row_raw(&e->rows[index[i]], e->depth, with_grad);
    body += r != NULL && r->z != NULL ? r->zn : rn + 5 * (rn / 65535 + 1);
  }
  sw_msgbuf_reserve(b, body);
  /* A zlib header (level 1: 0x78 0x01), the rows' blocks, an empty final
   * block and the adler-32 of the whole body, big-endian. */
  sw_msgbuf_put_u8(b, 0x78);
  sw_msgbuf_put_u8(b, 0x01);
  uint32_t adler = (uint32_t)adler32(0L, Z_NULL, 0);
  for (size_t i = 0; i < count && !b->err; i++) {
    const sw_enc_row *row = &e->rows[index[i]];
    size_t rn = sw_proto_row_raw(row, e->depth, with_grad);
    const sw_rowz_row *r = rows != NULL ? &rows[index[i]] : NULL;
    uint32_t ad;
    if (r != NULL && r->z != NULL) {
      sw_msgbuf_put_bytes(b, r->z, r->zn);
      ad = r->adler;
    } else {
      uint8_t *tmp = sw_rowz_scratch(c, rn);
      if (tmp == NULL) {
        sw_msgbuf_abort(b);
        return sw_diag_set(diag, SW_ENOMEM, "proto: ROWS: out of memory");
      }
      sw_proto_row_put(tmp, index[i], row, e->depth, with_grad);
      ad = (uint32_t)adler32(adler32(0L, Z_NULL, 0), tmp, (uInt)rn);
      sw__put_stored(b, tmp, rn);
    }
    adler = (uint32_t)adler32_combine(adler, ad, (z_off_t)rn);
  }
  sw_rowz_release(c);
  static const uint8_t last[2] = { 0x03, 0x00 };   /* an empty final fixed block */
  sw_msgbuf_put_bytes(b, last, 2);
  sw_msgbuf_put_u8(b, (uint8_t)(adler >> 24));
  sw_msgbuf_put_u8(b, (uint8_t)(adler >> 16));
  sw_msgbuf_put_u8(b, (uint8_t)(adler >> 8));
  sw_msgbuf_put_u8(b, (uint8_t)adler);
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_rows_free(sw_msg_rows *m)
{
  free(m->index);
  free(m->rows);
  free(m->body);
  m->index = NULL;
  m->rows = NULL;
  m->body = NULL;
  m->count = 0;
}

/* A row's region as the wire has it (ncols columns of cw sides side by
 * side, esz-byte little-endian elements) rewritten in place as the row
 * reads it (sw_classify.h: each side's ncols elements in turn, in host
 * order), through tmp (as large as the region). */
static void
sw__sides_in_place(uint8_t *q, size_t ncols, size_t cw, size_t esz, uint8_t *tmp)
{
  memcpy(tmp, q, ncols * cw * esz);
  for (size_t c = 0; c < ncols; c++)
    for (size_t side = 0; side < cw; side++) {
      const uint8_t *src = tmp + (c * cw + side) * esz;
      uint8_t *dst = q + (side * ncols + c) * esz;
      if (esz == 1) {
        *dst = *src;
      } else {
        const uint16_t v = sw_le_ld16(src);
        memcpy(dst, &v, sizeof v);
      }
    }
}

int
sw_proto_decode_rows(sw_msg_rows *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t axis, depth, grad, zero;
  uint32_t raw_len;
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &depth);
  sw_rd_get_u8(&r, &grad);
  sw_rd_get_u8(&r, &zero);
  for (int a = 0; a < 3; a++)
    sw_rd_get_u32(&r, &out->n[a]);
  sw_rd_get_u32(&r, &out->count);
  sw_rd_get_u32(&r, &raw_len);
  if (r.err)
    return sw_rd_end(&r, "ROWS", diag);
  if (axis > 2 || (depth != 1 && depth != 2) || grad > 1 || zero != 0)
    return sw_diag_set(diag, SW_EPARSE, "proto: ROWS axis %u, depth %u, grad %u, pad %u",
                       (unsigned)axis, (unsigned)depth, (unsigned)grad, (unsigned)zero);
  for (int a = 0; a < 3; a++)
    if (out->n[a] < 2 || out->n[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: ROWS n[%d] = %lu (2..%d)", a,
                         (unsigned long)out->n[a], SW_PROTO_MAX_DIM);
  out->axis = axis;
  out->depth = depth;
  out->grad = grad;
  uint64_t nrows = sw_proto_rows_nrows(out->n, depth);
  if (out->count > nrows)
    return sw_diag_set(diag, SW_EPARSE, "proto: ROWS sends %lu rows of %llu",
                       (unsigned long)out->count, (unsigned long long)nrows);
  /* What the fields imply bounds the inflated size before anything is
   * allocated for it. */
  uint64_t cap = (uint64_t)out->count * sw__row_max(out->n[0], depth, grad);
  if (cap > SW_PROTO_MAX_RAW)
    cap = SW_PROTO_MAX_RAW;
  if (raw_len > cap || raw_len < 12ull * out->count)
    return sw_diag_set(diag, raw_len > cap ? SW_ETOOBIG : SW_EPARSE,
                       "proto: ROWS body of %lu bytes for %lu rows of %lu cells",
                       (unsigned long)raw_len, (unsigned long)out->count,
                       (unsigned long)out->n[0]);
  size_t zn = sw_rd_left(&r);
  const uint8_t *z = sw_rd_get_ptr(&r, zn);
  uint8_t *body = NULL;
  int err = sw_zbody_inflate(&body, raw_len, z, zn, "ROWS", diag);
  if (err)
    return err;
  out->body = body;
  out->body_len = raw_len;
  out->index = malloc(((size_t)out->count + 1) * sizeof *out->index);
  out->rows = calloc((size_t)out->count + 1, sizeof *out->rows);
  /* A row has at most 2 n[0] columns (checked below). */
  const size_t cw = 2 * (size_t)depth;
  uint8_t *tmp = malloc(2 * (size_t)out->n[0] * cw * sizeof(uint16_t));
  if (out->index == NULL || out->rows == NULL || tmp == NULL) {
    free(tmp);
    sw_proto_rows_free(out);
    return sw_diag_set(diag, SW_ENOMEM, "proto: ROWS: out of memory");
  }

  /* Walk the body, checking every count against the bytes that remain and
   * the dims, and rewrite each value in host order in place (a no-op on
   * little-endian hosts) and each region's sides one after another, so
   * that the rows can point into the body. */
  size_t off = 0, left = raw_len;
  for (uint32_t i = 0; i < out->count; i++) {
    if (left < 12) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)i);
      goto fail;
    }
    uint8_t *h = body + off;
    uint32_t idx = sw_le_ld32(h), nruns = sw_le_ld32(h + 4), ncols = sw_le_ld32(h + 8);
    if (idx >= nrows || (i > 0 && idx <= out->index[i - 1])) {
      err = sw_diag_set(diag, SW_EPARSE,
                        "proto: ROWS row index %lu out of range (%llu) or not increasing",
                        (unsigned long)idx, (unsigned long long)nrows);
      goto fail;
    }
    if (nruns > out->n[0] || ncols > 2 * out->n[0] || (nruns == 0) != (ncols == 0)) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS row %lu has %lu runs, %lu columns",
                        (unsigned long)idx, (unsigned long)nruns, (unsigned long)ncols);
      goto fail;
    }
    if (12 + 8 * (size_t)nruns > left) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)idx);
      goto fail;
    }
    uint32_t v[3] = { idx, nruns, ncols };
    memcpy(h, v, sizeof v);
    out->index[i] = idx;
    sw_enc_row *row = &out->rows[i];
    row->nruns = nruns;
    row->ncols = ncols;
    uint8_t *q = h + 12;
    uint64_t end = 0, cols = 0;
    for (uint32_t k = 0; k < nruns; k++, q += 8) {
      sw_run run = { sw_le_ld32(q), sw_le_ld32(q + 4) };
      if (run.len == 0 || run.start < end || (uint64_t)run.start + run.len > out->n[0]) {
        err = sw_diag_set(diag, SW_EPARSE,
                          "proto: ROWS row %lu run %lu [%lu, +%lu) is empty, overlapping "
                          "or past %lu cells",
                          (unsigned long)idx, (unsigned long)k, (unsigned long)run.start,
                          (unsigned long)run.len, (unsigned long)out->n[0]);
        goto fail;
      }
      end = (uint64_t)run.start + run.len;
      cols += (uint64_t)run.len + 1;
      memcpy(q, &run, sizeof run);
    }
    if (cols != ncols) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS row %lu has %lu columns, its runs %llu",
                        (unsigned long)idx, (unsigned long)ncols, (unsigned long long)cols);
      goto fail;
    }
    size_t need = 12 + 8 * (size_t)nruns + (size_t)ncols * 2 * cw +
                  (grad ? (size_t)sw__grad_raw(ncols, depth) : 0);
    if (need > left) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)idx);
      goto fail;
    }
    row->runs = nruns ? (const sw_run *)(void *)(h + 12) : NULL;
    row->codes = ncols ? (const uint16_t *)(void *)q : NULL;
    sw__sides_in_place(q, ncols, cw, 2, tmp);
    q += 2 * (size_t)ncols * cw;
    if (grad) {
      /* Every u16 is a direction code and every u8 a length code (the
       * compositor's length table has 256 entries): only the padding is
       * checked. */
      const size_t ng = (size_t)ncols * cw, pad = ((ng + 3) & ~(size_t)3) - ng;
      row->norm = ncols ? (const uint16_t *)(void *)q : NULL;
      sw__sides_in_place(q, ncols, cw, 2, tmp);
      q += 2 * ng;
      row->glen = ncols ? (const uint8_t *)q : NULL;
      sw__sides_in_place(q, ncols, cw, 1, tmp);
      for (size_t k = 0; k < pad; k++)
        if (q[ng + k] != 0) {
          err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS row %lu has non-zero padding",
                            (unsigned long)idx);
          goto fail;
        }
    }
    off += need;
    left -= need;
  }
  if (left != 0) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS body has %zu bytes after its rows", left);
    goto fail;
  }
  free(tmp);
  return 0;
fail:
  free(tmp);
  sw_proto_rows_free(out);
  return err;
}

int
sw_proto_rows_check(const sw_msg_rows *m, const sw_msg_scene *scene, sw_diag *diag)
{
  for (int a = 0; a < 3; a++) {
    uint32_t d = scene->dims[(m->axis + 1 + a) % 3];
    uint32_t want = d > 1 ? d : 2;
    if (m->n[a] != want)
      return sw_diag_set(diag, SW_EPARSE, "proto: ROWS n[%d] = %lu, the scene's axis %d gives %lu",
                         a, (unsigned long)m->n[a], m->axis, (unsigned long)want);
  }
  if (m->depth != scene->depth || m->grad != scene->shade)
    return sw_diag_set(diag, SW_EPARSE,
                       "proto: ROWS depth %d, gradients %d; scene depth %d, shade %d",
                       m->depth, m->grad, scene->depth, scene->shade);
  const size_t cw = 2 * (size_t)m->depth;
  for (uint32_t i = 0; i < m->count; i++) {
    const sw_enc_row *row = &m->rows[i];
    for (size_t k = 0; k < (size_t)row->ncols * cw; k++)
      if (row->codes[k] > scene->qmax)
        return sw_diag_set(diag, SW_ERANGE, "proto: ROWS row %lu has code %u > qmax %lu",
                           (unsigned long)m->index[i], (unsigned)row->codes[k],
                           (unsigned long)scene->qmax);
  }
  return 0;
}

/* ---- DROP_ROWS ------------------------------------------------------------- */

int
sw_proto_encode_drop_rows(sw_msgbuf *b, uint32_t id, const sw_msg_drop_rows *m, sw_diag *diag)
{
  if (m->axis < 0 || m->axis > 2)
    return sw_diag_set(diag, SW_EINVAL, "proto: DROP_ROWS axis %d", m->axis);
  for (uint32_t i = 1; i < m->count; i++)
    if (m->index[i] <= m->index[i - 1])
      return sw_diag_set(diag, SW_EINVAL, "proto: DROP_ROWS indices not increasing");
  int err = sw_msgbuf_begin(b, SW_MSG_DROP_ROWS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: DROP_ROWS: %s", sw_strerror(err));
  sw_msgbuf_put_u8(b, (uint8_t)m->axis);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_u32(b, m->count);
  sw_msgbuf_reserve(b, 4 * (size_t)m->count);
  for (uint32_t i = 0; i < m->count; i++)
    sw_msgbuf_put_u32(b, m->index[i]);
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_drop_rows_free(sw_msg_drop_rows *m)
{
  free(m->index);
  m->index = NULL;
  m->count = 0;
}

int
sw_proto_decode_drop_rows(sw_msg_drop_rows *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t axis, z8;
  uint16_t z16;
  uint32_t count;
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &z8);
  sw_rd_get_u16(&r, &z16);
  sw_rd_get_u32(&r, &count);
  if (r.err)
    return sw_rd_end(&r, "DROP_ROWS", diag);
  if (axis > 2 || z8 || z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: DROP_ROWS axis %u", (unsigned)axis);
  if (sw_rd_left(&r) / 4 != count || sw_rd_left(&r) % 4)
    return sw_diag_set(diag, sw_rd_left(&r) / 4 < count ? SW_ETRUNC : SW_EPARSE,
                       "proto: DROP_ROWS lists %lu rows in %zu bytes", (unsigned long)count,
                       sw_rd_left(&r));
  out->index = malloc(((size_t)count + 1) * sizeof *out->index);
  if (out->index == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: DROP_ROWS: out of memory");
  out->axis = axis;
  out->count = count;
  for (uint32_t i = 0; i < count; i++) {
    sw_rd_get_u32(&r, &out->index[i]);
    if (i > 0 && out->index[i] <= out->index[i - 1]) {
      sw_proto_drop_rows_free(out);
      return sw_diag_set(diag, SW_EPARSE, "proto: DROP_ROWS indices not increasing");
    }
  }
  return sw_rd_end(&r, "DROP_ROWS", diag);
}
