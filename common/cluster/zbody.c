/* zbody.c: the zlib bodies of ROWS, STRIP and BAND (sw_zbody.h): a deflate
 * (or raw, or run-coded) writer into a message buffer, an inflate with a
 * hard output cap, and the run-coded bodies' decoder. */
#include "sw_zbody.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sw_image.h"

int
sw_zbody_init(sw_zbody *w, sw_msgbuf *b, int level)
{
  memset(&w->z, 0, sizeof w->z);
  w->b = b;
  w->tn = 0;
  w->err = 0;
  w->live = 0;
  w->raw = level == SW_PROTO_LEVEL_RAW;
  w->runs = w->open = 0;
  w->ch = 1;
  w->skip = 0;
  w->cnt = 0;
  w->cnt_at = 0;
  if (w->raw)
    return 0;
  if (level < -1 || level > 9)
    return w->err = SW_EINVAL;
  /* Z_RLE: the bodies are float scanlines and 16-bit codes, whose
   * redundancy is runs (empty margins, transparent space).  It is the
   * fastest strategy and, on rendered strips, compresses as well as the
   * default (a 1.4 MB CT strip: 275 KB in 4.3 ms against 285 KB in 9.1 ms). */
  if (deflateInit2(&w->z, level, Z_DEFLATED, 15, 8, Z_RLE) != Z_OK)
    return w->err = SW_ENOMEM;
  w->live = 1;
  return 0;
}

int
sw_zbody_init_runs(sw_zbody *w, sw_msgbuf *b, int channels)
{
  sw_zbody_init(w, b, SW_PROTO_LEVEL_RAW);   /* no stream: nothing to set up */
  if (channels < 1 || channels > 4)
    return w->err = SW_EINVAL;
  w->runs = 1;
  w->ch = channels;
  w->nruns = 0;
  w->nruns_at = b->n;
  if (sw_msgbuf_put_u32(b, 0))   /* the count, patched in by sw_zbody_finish */
    return w->err = b->err;
  return 0;
}

void
sw_zbody_end(sw_zbody *w)
{
  if (w->live)
    deflateEnd(&w->z);
  w->live = 0;
}

/* Deflates the staged bytes (and finishes the stream when `final`). */
int
sw_zbody_flush(sw_zbody *w, int final)
{
  if (w->err)
    return w->err;
  sw_msgbuf *b = w->b;
  if (w->raw) {
    int err = sw_msgbuf_put_bytes(b, w->tmp, w->tn);
    w->tn = 0;
    return err ? (w->err = b->err = err) : 0;
  }
  w->z.next_in = w->tmp;
  w->z.avail_in = (uInt)w->tn;
  for (;;) {
    int err = sw_msgbuf_reserve(b, 65536);
    if (err)
      return w->err = b->err = err;
    size_t room = b->cap - b->n;
    if (room > UINT_MAX)
      room = UINT_MAX;
    w->z.next_out = b->p + b->n;
    w->z.avail_out = (uInt)room;
    int ret = deflate(&w->z, final ? Z_FINISH : Z_NO_FLUSH);
    b->n += room - w->z.avail_out;
    if (ret == Z_STREAM_END)
      break;
    if (ret != Z_OK && ret != Z_BUF_ERROR)
      return w->err = b->err = SW_EINVAL;
    if (!final && w->z.avail_in == 0)
      break;
  }
  w->tn = 0;
  return 0;
}


uint64_t
sw_zbody_runs_bytes(const float *p, size_t npx, int channels)
{
  uint64_t runs = 0, lit = 0;
  int in = 0;
  for (size_t i = 0; i < npx; i++) {
    int z = sw_pixel_zero(p + i * (size_t)channels, channels);
    runs += !z && !in;
    lit += !z;
    in = !z;
  }
  return 4 + 8 * runs + 4 * (uint64_t)channels * lit;
}

/* Ends the open run: its count patched in where it was reserved. */
static void
sw__run_close(sw_zbody *w)
{
  if (w->open && !w->err)
    sw_le_st32(w->b->p + w->cnt_at, w->cnt);
  w->open = 0;
}

/* Run-coded: the zero pixels counted, each run of others appended with
 * its skip and count (runs go on across calls: the body is one sequence of
 * pixels however the caller hands them over). */
static int
sw__runs_put(sw_zbody *w, const float *p, size_t n)
{
  const int ch = w->ch;
  sw_msgbuf *b = w->b;
  if (n % (size_t)ch)
    return w->err = b->err = SW_EINVAL;
  const size_t npx = n / (size_t)ch;
  size_t i = 0;
  while (i < npx && !w->err) {
    size_t j = i;
    while (j < npx && sw_pixel_zero(p + j * ch, ch))
      j++;
    if (j > i) {
      sw__run_close(w);
      w->skip += j - i;
      i = j;
      continue;
    }
    while (j < npx && !sw_pixel_zero(p + j * ch, ch))
      j++;
    if (!w->open) {
      /* skip fits: a body is at most SW_PROTO_MAX_RAW / 4 floats. */
      sw_msgbuf_put_u32(b, (uint32_t)w->skip);
      w->cnt_at = b->n;
      sw_msgbuf_put_u32(b, 0);
      w->skip = 0;
      w->cnt = 0;
      w->open = 1;
      w->nruns++;
    }
    w->cnt += (uint32_t)(j - i);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    sw_msgbuf_put_bytes(b, p + i * ch, (j - i) * (size_t)ch * sizeof *p);
#else
    for (size_t k = i * ch; k < j * ch; k++)
      sw_msgbuf_put_f32(b, p[k]);
#endif
    if (b->err)
      w->err = b->err;
    i = j;
  }
  return w->err;
}

int
sw_zbody_f32s(sw_zbody *w, const float *p, size_t n)
{
  if (w->runs)
    return w->err ? w->err : sw__runs_put(w, p, n);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  const uint8_t *s = (const uint8_t *)p;
  size_t left = n * sizeof *p;
  /* Raw: straight into the message, not through the staging buffer. */
  if (w->raw && !w->err && sw_zbody_flush(w, 0) == 0 && sw_msgbuf_put_bytes(w->b, s, left))
    w->err = w->b->err;
  if (w->raw)
    return w->err;
  while (left > 0 && !w->err) {
    if (w->tn == sizeof w->tmp && sw_zbody_flush(w, 0))
      break;
    size_t k = sizeof w->tmp - w->tn;
    k = k < left ? k : left;
    memcpy(w->tmp + w->tn, s, k);
    w->tn += k;
    s += k;
    left -= k;
  }
#else
  for (size_t i = 0; i < n && !w->err; i++)
    sw_zbody_f32(w, p[i]);
#endif
  return w->err;
}

int
sw_zbody_finish(sw_zbody *w)
{
  if (w->runs) {
    sw__run_close(w);
    if (!w->err)
      sw_le_st32(w->b->p + w->nruns_at, w->nruns);
  }
  sw_zbody_flush(w, 1);
  sw_zbody_end(w);
  if (w->err)
    w->b->err = w->err;
  return w->err;
}

/* Inflates exactly `want` bytes from src into a fresh buffer.  The buffer
 * grows with the output actually produced (never beyond want + 1, the one
 * extra byte detecting a stream that inflates past what the fields imply),
 * so a small hostile stream cannot make us allocate its declared size. */
int
sw_zbody_inflate(uint8_t **out, size_t want, const uint8_t *src, size_t n,
            const char *what, sw_diag *diag)
{
  *out = NULL;
  /* Deflate cannot expand more than about 1032:1; a body declaring more is
   * lying, and we refuse before allocating. */
  if (want / 1032 > n + 64)
    return sw_diag_set(diag, SW_EPARSE,
                       "proto: %s declares %zu inflated bytes from a %zu-byte body",
                       what, want, n);
  if (n > UINT_MAX || want >= SIZE_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %s body too large", what);
  z_stream z;
  memset(&z, 0, sizeof z);
  if (inflateInit(&z) != Z_OK)
    return sw_diag_set(diag, SW_ENOMEM, "proto: %s: inflateInit failed", what);
  size_t limit = want + 1;
  size_t cap = 4 * n + 65536;
  if (cap > limit)
    cap = limit;
  uint8_t *buf = malloc(cap);
  int err = 0;
  size_t got = 0;
  if (buf == NULL) {
    err = sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
    goto done;
  }
  z.next_in = (Bytef *)(uintptr_t)src;   /* zlib does not write its input */
  z.avail_in = (uInt)n;
  for (;;) {
    if (got == cap) {
      if (cap == limit) {
        err = sw_diag_set(diag, SW_ETOOBIG, "proto: %s inflates past its %zu declared bytes",
                          what, want);
        goto done;
      }
      size_t ncap = cap > limit / 2 ? limit : 2 * cap;
      uint8_t *nb = realloc(buf, ncap);
      if (nb == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
        goto done;
      }
      buf = nb;
      cap = ncap;
    }
    size_t room = cap - got;
    if (room > UINT_MAX)
      room = UINT_MAX;
    z.next_out = buf + got;
    z.avail_out = (uInt)room;
    int ret = inflate(&z, Z_NO_FLUSH);
    got += room - z.avail_out;
    if (ret == Z_STREAM_END)
      break;
    if (ret == Z_OK)
      continue;
    if (ret == Z_BUF_ERROR && z.avail_in == 0) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: %s compressed body ends early", what);
      goto done;
    }
    if (ret == Z_BUF_ERROR)
      continue;   /* output full: grow and retry */
    err = sw_diag_set(diag, ret == Z_MEM_ERROR ? SW_ENOMEM : SW_EPARSE,
                      "proto: %s compressed body is corrupt (%s)", what,
                      z.msg ? z.msg : "zlib error");
    goto done;
  }
  if (got > want) {
    err = sw_diag_set(diag, SW_ETOOBIG, "proto: %s inflates past its %zu declared bytes",
                      what, want);
  } else if (got < want) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: %s inflates to %zu bytes, %zu declared",
                      what, got, want);
  } else if (z.avail_in != 0) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: %s has %u bytes after its compressed body",
                      what, (unsigned)z.avail_in);
  }
done:
  inflateEnd(&z);
  if (err) {
    free(buf);
    return err;
  }
  *out = buf;
  return 0;
}

int
sw_zbody_unruns(float *dst, size_t npx, int channels, const uint8_t *src, size_t n,
                const char *what, sw_diag *diag)
{
  if (channels < 1 || channels > 4)
    return sw_diag_set(diag, SW_EINVAL, "proto: %s run-coded with %d channels", what, channels);
  const size_t ch = (size_t)channels;
  if (n < 4)
    return sw_diag_set(diag, SW_ETRUNC, "proto: %s run-coded body of %zu bytes has no count",
                       what, n);
  const uint64_t nruns = sw_le_ld32(src);
  size_t at = 4, px = 0;   /* bytes of src read, pixels of dst written */
  for (uint64_t k = 0; k < nruns; k++) {
    if (n - at < 8)
      return sw_diag_set(diag, SW_ETRUNC, "proto: %s run %llu cut short in its header (%zu bytes)",
                         what, (unsigned long long)k, n - at);
    const uint64_t skip = sw_le_ld32(src + at), cnt = sw_le_ld32(src + at + 4);
    at += 8;
    if (cnt == 0)
      return sw_diag_set(diag, SW_EPARSE, "proto: %s run %llu has no pixels", what,
                         (unsigned long long)k);
    if (skip == 0 && k > 0)
      return sw_diag_set(diag, SW_EPARSE, "proto: %s run %llu is adjacent to the one before",
                         what, (unsigned long long)k);
    if (skip + cnt > npx - px)   /* px <= npx; u64 sums of u32s do not wrap */
      return sw_diag_set(diag, SW_EPARSE,
                         "proto: %s run %llu of %llu pixels after %llu ends past the %zu pixels",
                         what, (unsigned long long)k, (unsigned long long)cnt,
                         (unsigned long long)skip, npx);
    const size_t nf = (size_t)cnt * ch;
    if ((n - at) / 4 < nf)
      return sw_diag_set(diag, SW_ETRUNC, "proto: %s run %llu of %zu floats cut short at %zu bytes",
                         what, (unsigned long long)k, nf, n - at);
    memset(dst + px * ch, 0, (size_t)skip * ch * sizeof *dst);
    px += (size_t)skip;
    float *o = dst + px * ch;
    const uint8_t *q = src + at;
    for (size_t i = 0; i < nf; i++) {
      float f = sw_le_bits_f32(sw_le_ld32(q + 4 * i));
      if (!isfinite(f))
        return sw_diag_set(diag, SW_ERANGE, "proto: %s has a non-finite value at %zu", what,
                           px * ch + i);
      o[i] = f;
    }
    at += 4 * nf;
    px += (size_t)cnt;
  }
  if (at != n)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s has %zu bytes after its %llu runs", what,
                       n - at, (unsigned long long)nruns);
  memset(dst + px * ch, 0, (npx - px) * ch * sizeof *dst);
  return 0;
}
