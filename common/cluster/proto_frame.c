/* proto_frame.c: a frame's job and its answer (sw_proto_frame.h): FRAME (the
 * view, the mode and the strips or range a worker renders) and STRIP (a
 * rendered strip in a zlib body) and BAND (a strip warped into its band of
 * the final image). */
#include "sw_proto_frame.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sw_le.h"
#include "sw_rd.h"
#include "sw_zbody.h"

/* ---- FRAME ----------------------------------------------------------------- */

static int
sw__frame_check(const sw_msg_frame *m, sw_diag *diag)
{
  const sw_view *v = &m->view;
  if (!isfinite(v->azimuth) || !isfinite(v->elevation) || !(isfinite(v->zoom) && v->zoom > 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME view azimuth %g, elevation %g, zoom %g",
                       v->azimuth, v->elevation, v->zoom);
  if (v->width < 1 || v->width > 65536 || v->height < 1 || v->height > 65536)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME image %dx%d", v->width, v->height);
  if (m->axis < 0 || m->axis > 2)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME axis %d", m->axis);
  if (m->mode < SW_FRAME_SHEARED || m->mode > SW_FRAME_SWAP)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME mode %d", m->mode);
  if ((m->flags & ~SW_FRAME_FLAGS) != 0 ||
      ((m->flags & SW_FRAME_BANDS) && m->mode != SW_FRAME_SHEARED))
    return sw_diag_set(diag, SW_EPARSE, "proto: FRAME flags 0x%x with mode %d", m->flags,
                       m->mode);
  /* A SWAP rank may have no layers (it still takes part in the rounds). */
  if (m->mode != SW_FRAME_SHEARED &&
      !((m->mode == SW_FRAME_SWAP ? m->lo <= m->hi : m->lo < m->hi) && m->hi <= SW_PROTO_MAX_DIM))
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME %s range [%lu, %lu)",
                       m->mode == SW_FRAME_ROWS ? "row" : "layer", (unsigned long)m->lo,
                       (unsigned long)m->hi);
  if (m->mode != SW_FRAME_SWAP) {
    if (m->nranks != 0 || m->ranks != NULL)
      return sw_diag_set(diag, SW_EINVAL, "proto: FRAME mode %d with ranks (SWAP only)",
                         m->mode);
  } else {
    if (m->nranks < 1 || m->nranks > SW_PROTO_MAX_PEERS || (m->nranks & (m->nranks - 1)))
      return sw_diag_set(diag, SW_ERANGE,
                         "proto: SWAP FRAME with %lu ranks (a power of two, 1..%d)",
                         (unsigned long)m->nranks, SW_PROTO_MAX_PEERS);
    if (m->ranks == NULL)
      return sw_diag_set(diag, SW_EINVAL, "proto: SWAP FRAME without its ranks");
    for (uint32_t i = 1; i < m->nranks; i++)
      for (uint32_t k = 0; k < i; k++)
        if (m->ranks[i] == m->ranks[k])
          return sw_diag_set(diag, SW_EPARSE, "proto: SWAP FRAME lists worker %lu twice",
                             (unsigned long)m->ranks[i]);
  }
  if (m->nstrips > SW_PROTO_MAX_STRIPS)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: FRAME with %lu strips",
                       (unsigned long)m->nstrips);
  for (uint32_t i = 0; i < m->nstrips; i++) {
    const sw_strip_range *s = &m->strips[i];
    if (s->v0 >= s->v1 || s->v1 > SW_PROTO_MAX_SCANLINE || (i > 0 && s->v0 < m->strips[i - 1].v1))
      return sw_diag_set(diag, SW_EPARSE,
                         "proto: FRAME strip %lu [%lu, %lu) is empty, too far or overlaps",
                         (unsigned long)i, (unsigned long)s->v0, (unsigned long)s->v1);
  }
  return 0;
}

int
sw_proto_encode_frame(sw_msgbuf *b, uint32_t frame_id, const sw_msg_frame *m, sw_diag *diag)
{
  int err = sw__frame_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_FRAME, frame_id);
  if (err)
    return sw_diag_set(diag, err, "proto: FRAME: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->view.azimuth);
  sw_msgbuf_put_f64(b, m->view.elevation);
  sw_msgbuf_put_u32(b, (uint32_t)m->view.width);
  sw_msgbuf_put_u32(b, (uint32_t)m->view.height);
  sw_msgbuf_put_f64(b, m->view.zoom);
  sw_msgbuf_put_u8(b, (uint8_t)m->axis);
  sw_msgbuf_put_u8(b, (uint8_t)m->mode);
  sw_msgbuf_put_u16(b, (uint16_t)m->flags);
  sw_msgbuf_put_u32(b, m->lo);
  sw_msgbuf_put_u32(b, m->hi);
  sw_msgbuf_put_u32(b, m->nstrips);
  for (uint32_t i = 0; i < m->nstrips; i++) {
    sw_msgbuf_put_u32(b, m->strips[i].v0);
    sw_msgbuf_put_u32(b, m->strips[i].v1);
  }
  /* Only SWAP frames carry ranks: the other modes' bytes are as before. */
  if (m->mode == SW_FRAME_SWAP) {
    sw_msgbuf_put_u32(b, m->nranks);
    for (uint32_t i = 0; i < m->nranks; i++)
      sw_msgbuf_put_u32(b, m->ranks[i]);
  }
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_frame_free(sw_msg_frame *m)
{
  free(m->strips);
  free(m->ranks);
  m->strips = NULL;
  m->nstrips = 0;
  m->ranks = NULL;
  m->nranks = 0;
}

int
sw_proto_decode_frame(sw_msg_frame *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint32_t w, h, nstrips, lo, hi;
  uint8_t axis, mode;
  uint16_t flags;
  sw_rd_get_f64(&r, &out->view.azimuth);
  sw_rd_get_f64(&r, &out->view.elevation);
  sw_rd_get_u32(&r, &w);
  sw_rd_get_u32(&r, &h);
  sw_rd_get_f64(&r, &out->view.zoom);
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &mode);
  sw_rd_get_u16(&r, &flags);
  sw_rd_get_u32(&r, &lo);
  sw_rd_get_u32(&r, &hi);
  sw_rd_get_u32(&r, &nstrips);
  if (r.err)
    return sw_rd_end(&r, "FRAME", diag);
  out->flags = flags;   /* checked with the rest (sw__frame_check) */
  out->mode = mode;
  out->lo = lo;
  out->hi = hi;
  if (w > 65536 || h > 65536 || nstrips > SW_PROTO_MAX_STRIPS)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME image %lux%lu, %lu strips",
                       (unsigned long)w, (unsigned long)h, (unsigned long)nstrips);
  /* A SWAP frame's rank list follows the strips (at least its count). */
  const int swap = mode == SW_FRAME_SWAP;
  size_t strip_bytes = 8 * (size_t)nstrips;
  size_t need = strip_bytes + (swap ? 4 : 0);
  if (sw_rd_left(&r) < need || (!swap && sw_rd_left(&r) != need))
    return sw_diag_set(diag, sw_rd_left(&r) < need ? SW_ETRUNC : SW_EPARSE,
                       "proto: FRAME lists %lu strips in %zu bytes", (unsigned long)nstrips,
                       sw_rd_left(&r));
  out->view.width = (int)w;
  out->view.height = (int)h;
  out->axis = axis;
  out->strips = malloc(((size_t)nstrips + 1) * sizeof *out->strips);
  if (out->strips == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: FRAME: out of memory");
  out->nstrips = nstrips;
  for (uint32_t i = 0; i < nstrips; i++) {
    sw_rd_get_u32(&r, &out->strips[i].v0);
    sw_rd_get_u32(&r, &out->strips[i].v1);
  }
  int err = 0;
  if (swap) {
    uint32_t nranks;
    sw_rd_get_u32(&r, &nranks);
    if (nranks > SW_PROTO_MAX_PEERS) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SWAP FRAME with %lu ranks (at most %d)",
                        (unsigned long)nranks, SW_PROTO_MAX_PEERS);
    } else if (sw_rd_left(&r) != 4 * (size_t)nranks) {
      err = sw_diag_set(diag, sw_rd_left(&r) < 4 * (size_t)nranks ? SW_ETRUNC : SW_EPARSE,
                        "proto: SWAP FRAME lists %lu ranks in %zu bytes",
                        (unsigned long)nranks, sw_rd_left(&r));
    } else {
      out->ranks = malloc(((size_t)nranks + 1) * sizeof *out->ranks);
      if (out->ranks == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "proto: FRAME: out of memory");
      } else {
        out->nranks = nranks;
        for (uint32_t i = 0; i < nranks; i++)
          sw_rd_get_u32(&r, &out->ranks[i]);
      }
    }
  }
  if (!err)
    err = sw_rd_end(&r, "FRAME", diag);
  if (!err)
    err = sw__frame_check(out, diag);
  if (err)
    sw_proto_frame_free(out);
  return err;
}

/* ---- STRIP ----------------------------------------------------------------- */

/* Floats in a strip, or 0 (with diag set) when its shape is invalid. */
static int
sw__strip_check(const sw_msg_strip *m, size_t *nfloats, sw_diag *diag)
{
  if (m->v0 >= m->v1 || m->v1 > SW_PROTO_MAX_SCANLINE || m->width < 1 ||
      m->width > SW_PROTO_MAX_SCANLINE || m->channels < 1 || m->channels > 4)
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP [%lu, %lu) of width %lu, %d channels",
                       (unsigned long)m->v0, (unsigned long)m->v1, (unsigned long)m->width,
                       m->channels);
  if (!(isfinite(m->render_ms) && m->render_ms >= 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP render time %g", m->render_ms);
  if (!(isfinite(m->cpu_ms) && m->cpu_ms >= 0 && m->cpu_ms <= SW_PROTO_MAX_CPU_MS))
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP CPU time %g ms", m->cpu_ms);
  if (!(isfinite(m->cpu_share) && m->cpu_share >= 0 && m->cpu_share <= SW_PROTO_MAX_CPU_SHARE))
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP CPU share %g", m->cpu_share);
  uint64_t nf = (uint64_t)m->width * (uint64_t)m->channels * (m->v1 - m->v0);
  if (nf > SW_PROTO_MAX_RAW / 4)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: STRIP of %llu floats",
                       (unsigned long long)nf);
  *nfloats = (size_t)nf;
  return 0;
}

/* The fixed fields STRIP and BAND share (48 bytes); the byte after the
 * channels says how the body is coded (protocol 6). */
static void
sw__strip_put(sw_msgbuf *b, const sw_msg_strip *m, int body)
{
  sw_msgbuf_put_u32(b, m->v0);
  sw_msgbuf_put_u32(b, m->v1);
  sw_msgbuf_put_u32(b, m->width);
  sw_msgbuf_put_u8(b, (uint8_t)m->channels);
  sw_msgbuf_put_u8(b, (uint8_t)body);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_f64(b, m->render_ms);
  sw_msgbuf_put_u64(b, m->samples);
  sw_msgbuf_put_f64(b, m->cpu_ms);
  sw_msgbuf_put_f64(b, m->cpu_share);
}

static int
sw__strip_get(sw_rd *r, sw_msg_strip *out, int *body, const char *what, sw_diag *diag)
{
  uint8_t channels, z8;
  uint16_t z16;
  sw_rd_get_u32(r, &out->v0);
  sw_rd_get_u32(r, &out->v1);
  sw_rd_get_u32(r, &out->width);
  sw_rd_get_u8(r, &channels);
  sw_rd_get_u8(r, &z8);
  sw_rd_get_u16(r, &z16);
  sw_rd_get_f64(r, &out->render_ms);
  sw_rd_get_u64(r, &out->samples);
  sw_rd_get_f64(r, &out->cpu_ms);
  sw_rd_get_f64(r, &out->cpu_share);
  if (r->err)
    return sw_rd_end(r, what, diag);
  if (z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s padding is not zero", what);
  if (z8 != SW_STRIP_BODY_ZLIB && z8 != SW_STRIP_BODY_RAW && z8 != SW_STRIP_BODY_SHM &&
      z8 != SW_STRIP_BODY_RUNS)
    return sw_diag_set(diag, SW_EPARSE,
                       "proto: %s body coding %u is not zlib (0), raw (1), a shared ring (2) "
                       "or runs (3)",
                       what, (unsigned)z8);
  *body = z8;
  out->channels = channels;
  out->body = z8;
  return 0;
}

/* A shared-memory body's place, as sw__shm_get reads it: u64 position,
 * u64 bytes of the nf floats. */
static void
sw__shm_put(sw_msgbuf *b, uint64_t pos, size_t nf)
{
  sw_msgbuf_put_u64(b, pos);
  sw_msgbuf_put_u64(b, 4 * (uint64_t)nf);
}

/* A shared-memory body's place: u64 position, u64 bytes, which must be
 * the nf floats the fixed fields imply; the end of the payload. */
static int
sw__shm_get(sw_rd *r, uint64_t *pos, size_t nf, const char *what, sw_diag *diag)
{
  uint64_t nb = 0;
  sw_rd_get_u64(r, pos);
  sw_rd_get_u64(r, &nb);
  int err = sw_rd_end(r, what, diag);
  if (!err && nb != 4 * (uint64_t)nf)
    err = sw_diag_set(diag, SW_EPARSE, "proto: %s body of %llu bytes, its fields say %llu", what,
                      (unsigned long long)nb, 4 * (unsigned long long)nf);
  return err;
}

/* Inflates a body of exactly nf little-endian floats, each finite, into a
 * fresh buffer of host floats; a raw one (body SW_STRIP_BODY_RAW) is
 * copied, and must be exactly those bytes; a run-coded one (pixels of ch
 * floats) is copied run by run, the left-out pixels zero.  *runs_bytes:
 * what the body takes or would take run-coded (sw_msg_strip). */
static int
sw__floats_inflate(float **out, size_t nf, int ch, sw_rd *r, int body, uint64_t *runs_bytes,
                   const char *what, sw_diag *diag)
{
  size_t zn = sw_rd_left(r);
  const uint8_t *z = sw_rd_get_ptr(r, zn);
  uint8_t *raw = NULL;
  *runs_bytes = body == SW_STRIP_BODY_RUNS ? zn : 4 * (uint64_t)nf;
  if (body == SW_STRIP_BODY_RUNS) {
    float *f = malloc(nf ? 4 * nf : 1);
    if (f == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
    int err = sw_zbody_unruns(f, nf / (size_t)ch, ch, z, zn, what, diag);
    if (err) {
      free(f);
      return err;
    }
    *out = f;
    return 0;
  }
  if (body == SW_STRIP_BODY_RAW) {
    if (zn != 4 * nf)
      return sw_diag_set(diag, zn < 4 * nf ? SW_ETRUNC : SW_EPARSE,
                         "proto: %s raw body of %zu bytes, its fields say %zu", what, zn,
                         4 * nf);
    if ((raw = malloc(zn ? zn : 1)) == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
  } else {
    int err = sw_zbody_inflate(&raw, 4 * nf, z, zn, what, diag);
    if (err)
      return err;
    z = raw;
  }
  /* Each float is read little-endian (from the body, or in place from what
   * inflated) and stored in host order. */
  for (size_t i = 0; i < nf; i++) {
    float f = sw_le_bits_f32(sw_le_ld32(z + 4 * i));
    if (!isfinite(f)) {
      free(raw);
      return sw_diag_set(diag, SW_ERANGE, "proto: %s has a non-finite value at %zu", what, i);
    }
    memcpy(raw + 4 * i, &f, sizeof f);
  }
  *out = (float *)(void *)raw;
  /* A deflated body's floats counted (a pass over what inflate just wrote,
   * a few percent of the inflate): raw bodies come from workers on fast
   * links, which answer run-coded, or where runs would be larger. */
  if (body == SW_STRIP_BODY_ZLIB) {
    uint64_t rb = sw_zbody_runs_bytes(*out, nf / (size_t)ch, ch);
    *runs_bytes = rb < *runs_bytes ? rb : *runs_bytes;
  }
  return 0;
}

/* The body coding a level asks for (run-coded may turn out raw). */
static int
sw__body_of(int level)
{
  return level == SW_PROTO_LEVEL_RAW    ? SW_STRIP_BODY_RAW
         : level == SW_PROTO_LEVEL_RUNS ? SW_STRIP_BODY_RUNS
                                        : SW_STRIP_BODY_ZLIB;
}

/* Writes a message's body of nf floats (pixels of ch) at level, the
 * floats handed over by put, and finishes the message.  A run-coded body
 * larger than raw (one-channel speckle: 8 bytes a run for 4 a pixel) is
 * written again raw, its coding byte (after STRIP's u32 v0, v1, width and
 * u8 channels) changed to say so. */
static int
sw__body_put(sw_msgbuf *b, int level, int ch, size_t nf,
             void (*put)(sw_zbody *, const void *), const void *m, const char *what,
             sw_diag *diag)
{
  if (b->err)
    return sw_msgbuf_finish(b, diag);
  const size_t body0 = b->n;
  sw_zbody w;
  if (level == SW_PROTO_LEVEL_RUNS ? sw_zbody_init_runs(&w, b, ch) : sw_zbody_init(&w, b, level)) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, w.err, "proto: %s: zlib level %d", what, level);
  }
  put(&w, m);
  sw_zbody_finish(&w);
  if (level == SW_PROTO_LEVEL_RUNS && !b->err && b->n - body0 > 4 * nf) {
    b->n = body0;
    b->p[b->start + SW_PROTO_HEADER_SIZE + 13] = SW_STRIP_BODY_RAW;
    sw_zbody_init(&w, b, SW_PROTO_LEVEL_RAW);
    put(&w, m);
    sw_zbody_finish(&w);
  }
  return sw_msgbuf_finish(b, diag);
}

static void
sw__strip_floats(sw_zbody *w, const void *p)
{
  const sw_msg_strip *m = p;
  sw_zbody_f32s(w, m->data, (size_t)m->width * (size_t)m->channels * (m->v1 - m->v0));
}

int
sw_proto_encode_strip(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m, int level,
                      sw_diag *diag)
{
  size_t nf;
  int err = sw__strip_check(m, &nf, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_STRIP, frame_id);
  if (err)
    return sw_diag_set(diag, err, "proto: STRIP: %s", sw_strerror(err));
  sw__strip_put(b, m, sw__body_of(level));
  return sw__body_put(b, level, m->channels, nf, sw__strip_floats, m, "STRIP", diag);
}

size_t
sw_proto_strip_bytes(const sw_msg_strip *m, sw_diag *diag)
{
  size_t nf;
  return sw__strip_check(m, &nf, diag) ? 0 : 4 * nf;
}

int
sw_proto_encode_strip_shm(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m,
                          uint64_t pos, sw_diag *diag)
{
  size_t nf;
  int err = sw__strip_check(m, &nf, diag);
  if (err)
    return err;
  if ((err = sw_msgbuf_begin(b, SW_MSG_STRIP, frame_id)) != 0)
    return sw_diag_set(diag, err, "proto: STRIP: %s", sw_strerror(err));
  sw__strip_put(b, m, SW_STRIP_BODY_SHM);
  sw__shm_put(b, pos, nf);
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_strip_free(sw_msg_strip *m)
{
  free(m->data);
  m->data = NULL;
}

int
sw_proto_decode_strip(sw_msg_strip *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  int body = 0;
  int err = sw__strip_get(&r, out, &body, "STRIP", diag);
  size_t nf;
  if (!err)
    err = sw__strip_check(out, &nf, diag);
  if (!err && out->body == SW_STRIP_BODY_SHM)
    return sw__shm_get(&r, &out->shm_pos, nf, "STRIP", diag);
  if (!err)
    err = sw__floats_inflate(&out->data, nf, out->channels, &r, body, &out->runs_bytes, "STRIP",
                             diag);
  return err;
}

/* ---- BAND ------------------------------------------------------------------ */

/* The floats of a band's body (border rows, then the runs' pixels), or an
 * error when its shape is invalid: sizes bounded, sums checked for
 * overflow before anything is allocated. */
static int
sw__band_check(const sw_msg_band *m, size_t *nfloats, sw_diag *diag)
{
  size_t strip_nf;
  int err = sw__strip_check(&m->strip, &strip_nf, diag);
  if (err)
    return err;
  if (!(isfinite(m->warp_ms) && m->warp_ms >= 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: BAND warp time %g", m->warp_ms);
  if (m->image_width < 1 || m->image_width > 65536 || m->image_height < 1 ||
      m->image_height > 65536 || m->y0 > m->y1 || m->y1 > m->image_height)
    return sw_diag_set(diag, SW_ERANGE, "proto: BAND rows [%lu, %lu) of a %lux%lu image",
                       (unsigned long)m->y0, (unsigned long)m->y1,
                       (unsigned long)m->image_width, (unsigned long)m->image_height);
  const uint64_t ch = (uint64_t)m->strip.channels;
  uint64_t nf = (uint64_t)SW_BAND_BORDERS(m->strip.v0, m->strip.v1) * m->strip.width * ch;
  for (uint32_t k = 0; k < m->y1 - m->y0; k++) {
    const sw_band_run *q = &m->runs[k];
    if (q->x0 > q->x1 || q->x1 > m->image_width)
      return sw_diag_set(diag, SW_ERANGE, "proto: BAND row %lu: pixels [%lu, %lu) of %lu",
                         (unsigned long)(m->y0 + k), (unsigned long)q->x0,
                         (unsigned long)q->x1, (unsigned long)m->image_width);
    nf += (uint64_t)(q->x1 - q->x0) * ch;   /* at most 65536^2 * 4 a band: no overflow */
  }
  if (nf > SW_PROTO_MAX_RAW / 4)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: BAND of %llu floats", (unsigned long long)nf);
  *nfloats = (size_t)nf;
  return 0;
}

/* A BAND's fields up to its body, into a begun message. */
static int
sw__band_head(sw_msgbuf *b, uint32_t frame_id, const sw_msg_band *m, int body, sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, SW_MSG_BAND, frame_id);
  if (err)
    return sw_diag_set(diag, err, "proto: BAND: %s", sw_strerror(err));
  sw__strip_put(b, &m->strip, body);
  sw_msgbuf_put_f64(b, m->warp_ms);
  sw_msgbuf_put_u32(b, m->image_width);
  sw_msgbuf_put_u32(b, m->image_height);
  sw_msgbuf_put_u32(b, m->y0);
  sw_msgbuf_put_u32(b, m->y1);
  for (uint32_t k = 0; k < m->y1 - m->y0; k++) {
    sw_msgbuf_put_u32(b, m->runs[k].x0);
    sw_msgbuf_put_u32(b, m->runs[k].x1);
  }
  return 0;
}

size_t
sw_proto_band_bytes(const sw_msg_band *m, sw_diag *diag)
{
  size_t nf;
  return sw__band_check(m, &nf, diag) ? 0 : 4 * nf;
}

void
sw_proto_band_body(const sw_msg_band *m, float *dst)
{
  const size_t ch = (size_t)m->strip.channels;
  size_t nb = (size_t)SW_BAND_BORDERS(m->strip.v0, m->strip.v1) * m->strip.width * ch;
  memcpy(dst, m->border, nb * sizeof *dst);
  dst += nb;
  for (uint32_t k = 0; k < m->y1 - m->y0; k++) {
    const float *row = m->image + ((size_t)(m->y0 + k) * m->image_width) * ch;
    size_t n = (size_t)(m->runs[k].x1 - m->runs[k].x0) * ch;
    memcpy(dst, row + m->runs[k].x0 * ch, n * sizeof *dst);
    dst += n;
  }
}

int
sw_proto_encode_band_shm(sw_msgbuf *b, uint32_t frame_id, const sw_msg_band *m, uint64_t pos,
                         sw_diag *diag)
{
  size_t nf;
  int err = sw__band_check(m, &nf, diag);
  if (err)
    return err;
  if ((err = sw__band_head(b, frame_id, m, SW_STRIP_BODY_SHM, diag)) != 0)
    return err;
  sw__shm_put(b, pos, nf);
  return sw_msgbuf_finish(b, diag);
}

/* A band's floats: its border rows, then each row's pixels [x0, x1). */
static void
sw__band_floats(sw_zbody *w, const void *p)
{
  const sw_msg_band *m = p;
  const size_t ch = (size_t)m->strip.channels;
  size_t nb = (size_t)SW_BAND_BORDERS(m->strip.v0, m->strip.v1) * m->strip.width * ch;
  sw_zbody_f32s(w, m->border, nb);
  for (uint32_t k = 0; k < m->y1 - m->y0 && !w->err; k++) {
    const float *row = m->image + ((size_t)(m->y0 + k) * m->image_width) * ch;
    sw_zbody_f32s(w, row + m->runs[k].x0 * ch, (size_t)(m->runs[k].x1 - m->runs[k].x0) * ch);
  }
}

int
sw_proto_encode_band(sw_msgbuf *b, uint32_t frame_id, const sw_msg_band *m, int level,
                     sw_diag *diag)
{
  size_t nf;
  int err = sw__band_check(m, &nf, diag);
  if (err)
    return err;
  if ((err = sw__band_head(b, frame_id, m, sw__body_of(level), diag)) != 0)
    return err;
  return sw__body_put(b, level, m->strip.channels, nf, sw__band_floats, m, "BAND", diag);
}

void
sw_proto_band_free(sw_msg_band *m)
{
  free(m->runs);
  free(m->border);
  m->runs = NULL;
  m->border = m->pixels = NULL;
}

int
sw_proto_decode_band(sw_msg_band *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  int body = 0;
  int err = sw__strip_get(&r, &out->strip, &body, "BAND", diag);
  if (err)
    return err;
  sw_rd_get_f64(&r, &out->warp_ms);
  sw_rd_get_u32(&r, &out->image_width);
  sw_rd_get_u32(&r, &out->image_height);
  sw_rd_get_u32(&r, &out->y0);
  sw_rd_get_u32(&r, &out->y1);
  if (r.err)
    return sw_rd_end(&r, "BAND", diag);
  if (out->y0 > out->y1 || out->y1 > 65536)
    return sw_diag_set(diag, SW_ERANGE, "proto: BAND rows [%lu, %lu)", (unsigned long)out->y0,
                       (unsigned long)out->y1);
  const size_t nrows = out->y1 - out->y0;
  if (sw_rd_left(&r) < 8 * nrows)
    return sw_diag_set(diag, SW_ETRUNC, "proto: BAND lists %zu rows in %zu bytes", nrows,
                       sw_rd_left(&r));
  out->runs = malloc((nrows + 1) * sizeof *out->runs);
  if (out->runs == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: BAND: out of memory");
  for (size_t k = 0; k < nrows; k++) {
    sw_rd_get_u32(&r, &out->runs[k].x0);
    sw_rd_get_u32(&r, &out->runs[k].x1);
  }
  size_t nf;
  err = sw__band_check(out, &nf, diag);
  if (!err && out->strip.body == SW_STRIP_BODY_SHM) {
    if ((err = sw__shm_get(&r, &out->strip.shm_pos, nf, "BAND", diag)) != 0)
      sw_proto_band_free(out);
    return err;
  }
  if (!err)
    err = sw__floats_inflate(&out->border, nf, out->strip.channels, &r, body,
                             &out->strip.runs_bytes, "BAND", diag);
  if (err) {
    sw_proto_band_free(out);
    return err;
  }
  out->pixels = out->border + (size_t)SW_BAND_BORDERS(out->strip.v0, out->strip.v1) *
                                  out->strip.width * (size_t)out->strip.channels;
  return 0;
}
