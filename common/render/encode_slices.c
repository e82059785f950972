/* encode_slices.c: the slices an encoding part reads (encode_int.h),
 * gathered a block at a time along the volume's contiguous axis whatever
 * the encoding's axis: rows for the z axis, 8 x 8 tiles transposed for the
 * x and y axes (SSE2 where the build has it, the portable loops otherwise
 * and at the edges).  The codes are the same either way.
 */
#include "encode_int.h"

#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif


#if defined(__SSE2__)
/* Eight codes from sample x on (consecutive samples), as 16-bit lanes: the
 * subtraction wraps as the scalar (uint16_t)(sample - off) does. */
static inline __attribute__((always_inline)) __m128i
sw__load8(const sw__src *s, size_t x, __m128i off, const int kind)
{
  switch (kind) {
  case 0: return _mm_loadu_si128((const __m128i *)(const void *)(s->q + x));
  case 1:
    return _mm_sub_epi16(_mm_unpacklo_epi8(_mm_loadl_epi64((const __m128i *)(const void *)(
                                               (const uint8_t *)s->raw + x)),
                                           _mm_setzero_si128()),
                         off);
  case 2: return _mm_sub_epi16(_mm_loadu_si128((const __m128i *)(const void *)((const int16_t *)s->raw + x)), off);
  default: return _mm_sub_epi16(_mm_loadu_si128((const __m128i *)(const void *)((const uint16_t *)s->raw + x)), off);
  }
}

/* An 8 x 8 tile transposed: source rows r (samples x + r rs on, eight
 * consecutive each) become dst[c][0 .. 7], column c of the tile.  The
 * gathers' scalar loops read one sample of a cache line and write one
 * element of a line per step; a tile reads and writes 16 bytes at a time. */
static inline __attribute__((always_inline)) void
sw__tile8(const sw__src *s, size_t x, size_t rs, uint16_t *const dst[8], __m128i off,
          const int kind)
{
  __m128i r[8], t[8], u[8];
  for (int i = 0; i < 8; i++)
    r[i] = sw__load8(s, x + (size_t)i * rs, off, kind);
  for (int i = 0; i < 4; i++) {
    t[2 * i] = _mm_unpacklo_epi16(r[2 * i], r[2 * i + 1]);
    t[2 * i + 1] = _mm_unpackhi_epi16(r[2 * i], r[2 * i + 1]);
  }
  for (int h = 0; h < 2; h++) {   /* rows 0-3, then 4-7 */
    u[4 * h] = _mm_unpacklo_epi32(t[4 * h], t[4 * h + 2]);
    u[4 * h + 1] = _mm_unpackhi_epi32(t[4 * h], t[4 * h + 2]);
    u[4 * h + 2] = _mm_unpacklo_epi32(t[4 * h + 1], t[4 * h + 3]);
    u[4 * h + 3] = _mm_unpackhi_epi32(t[4 * h + 1], t[4 * h + 3]);
  }
  for (int i = 0; i < 4; i++) {
    _mm_storeu_si128((__m128i *)(void *)dst[2 * i], _mm_unpacklo_epi64(u[i], u[4 + i]));
    _mm_storeu_si128((__m128i *)(void *)dst[2 * i + 1], _mm_unpackhi_epi64(u[i], u[4 + i]));
  }
}
#endif

static inline __attribute__((always_inline)) void
sw__gather_kind(sw__slices *sl, size_t ks, size_t nb, size_t o, const int kind)
{
  const sw__src *s = sl->src;
  const size_t ni = sl->ni, nj = sl->nj, s0 = sl->sr[0], s1 = sl->sr[1], s2 = sl->sr[2];
#if defined(__SSE2__)
  const __m128i off = _mm_set1_epi16((short)(uint16_t)(s->off & 0xffff));
#endif
  if (s0 == 1) {
    for (size_t b = 0; b < nb; b++) {
      uint16_t *d = sl->pl[o + b];
      for (size_t j = 0; j < nj; j++) {
        const size_t x = (ks + b) * s2 + j * s1;
        if (kind == 0) {
          memcpy(d + j * ni, s->q + x, ni * sizeof *d);
        } else {
          size_t i = 0;
#if defined(__SSE2__)
          for (; i + 8 <= ni; i += 8)
            _mm_storeu_si128((__m128i *)(void *)(d + j * ni + i), sw__load8(s, x + i, off, kind));
#endif
          for (; i < ni; i++)
            d[j * ni + i] = sw__code_at(s, x + i, kind);
        }
      }
    }
  } else if (s1 == 1) {
    /* The y-axis encoding: each plane transposed, 8 x 8 tiles at a time. */
    for (size_t b = 0; b < nb; b++) {
      uint16_t *d = sl->pl[o + b];
      const size_t x = (ks + b) * s2;
      size_t i = 0;
#if defined(__SSE2__)
      for (; i + 8 <= ni; i += 8) {
        size_t j = 0;
        for (; j + 8 <= nj; j += 8) {
          uint16_t *dst[8];
          for (int c = 0; c < 8; c++)
            dst[c] = d + (j + (size_t)c) * ni + i;
          sw__tile8(s, x + i * s0 + j, s0, dst, off, kind);
        }
        for (; j < nj; j++)
          for (size_t r = 0; r < 8; r++)
            d[j * ni + i + r] = sw__code_at(s, x + (i + r) * s0 + j, kind);
      }
#endif
      for (; i < ni; i++)
        for (size_t j = 0; j < nj; j++)
          d[j * ni + i] = sw__code_at(s, x + i * s0 + j, kind);
    }
  } else {
    /* The x-axis encoding: the block's slices are consecutive samples, so
     * a tile takes eight slices of eight rows. */
    size_t b0 = 0;
#if defined(__SSE2__)
    if (s2 == 1) {
      /* The tiles of eight rows across the whole block before the next
       * rows: each source cache line is read once (with the block's
       * eighths outermost, every pass read the whole volume's lines again,
       * 1.9 MB of them on cthead, past the L2 cache: the x axis spent 40%
       * of its time here). */
      const size_t b8 = nb & ~(size_t)7;
      for (size_t j = 0; j < nj; j++) {
        size_t i = 0;
        for (; i + 8 <= ni; i += 8)
          for (size_t b = 0; b < b8; b += 8) {
            uint16_t *dst[8];
            for (int c = 0; c < 8; c++)
              dst[c] = sl->pl[o + b + (size_t)c] + j * ni + i;
            sw__tile8(s, ks + b + j * s1 + i * s0, s0, dst, off, kind);
          }
        for (; i < ni; i++)
          for (size_t b = 0; b < b8; b++)
            sl->pl[o + b][j * ni + i] = sw__code_at(s, ks + b + j * s1 + i * s0, kind);
      }
      b0 = b8;
    }
#endif
    for (size_t j = 0; j < nj; j++)
      for (size_t i = 0; i < ni; i++) {
        const size_t x = ks * s2 + j * s1 + i * s0;
        for (size_t b = b0; b < nb; b++)
          sl->pl[o + b][j * ni + i] = sw__code_at(s, x + b * s2, kind);
      }
  }
}

/* Slice k, gathered with the block from it on if not held: parts ask for
 * their slices in increasing order, and the last one held is kept (a slab
 * needs slices k and k+1). */
const uint16_t *
sw__slice(sw__slices *sl, size_t k)
{
  if (k >= sl->k0 && k < sl->k0 + sl->n)
    return sl->pl[k - sl->k0];
  size_t o = 0;
  if (sl->n > 0 && sl->k0 + sl->n == k) {
    uint16_t *last = sl->pl[sl->n - 1];
    sl->pl[sl->n - 1] = sl->pl[0];
    sl->pl[0] = last;
    sl->k0 = k - 1;
    o = 1;
  } else {
    sl->k0 = k;
  }
  size_t nb = sl->kend - k < sl->blk ? sl->kend - k : sl->blk;
  switch (sl->src->kind) {
  case 0: sw__gather_kind(sl, k, nb, o, 0); break;
  case 1: sw__gather_kind(sl, k, nb, o, 1); break;
  case 2: sw__gather_kind(sl, k, nb, o, 2); break;
  default: sw__gather_kind(sl, k, nb, o, 3); break;
  }
  sl->n = o + nb;
  return sl->pl[k - sl->k0];
}
