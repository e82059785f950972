/* encode_zrun.c: which codes and cells an encoding may skip
 * (encode_int.h): a row's zero runs, found from sw_classifier.zrun a few
 * intervals at a time, and a cell row's skip bits from its rows' runs.
 * Split from encode.c, which calls them once per voxel row and cell row;
 * a row is hundreds of codes, so the call costs nothing against it.
 */
#include "encode_int.h"

#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

void
sw__ztab_init(sw__ztab *t, const sw_classifier *c)
{
  t->n = 0;
  int n = 0;
  for (uint32_t q = 0; q <= c->qmax; q++) {
    const int32_t z = c->zrun[q];
    if (q > 0 && z == c->zrun[q - 1])
      continue;
    if (n == SW__ZIV || z < -1 || z > INT16_MAX)
      return;
    t->start[n] = (uint16_t)q;
    t->val[n++] = (int16_t)z;
  }
  t->n = n;
}

#if defined(__SSE2__)
/* sw__zrow's codes x .. on, eight at a time, with nint intervals (a
 * constant where this is inlined, so the starts and steps stay in
 * registers): val[0] plus, for each later start the code reaches, the step
 * there; codes compared as signed 16-bit numbers less 2^15. */
static inline __attribute__((always_inline)) size_t
sw__zrow8(const sw__ztab *t, const uint16_t *q, size_t n, int32_t *z, const int nint)
{
  const __m128i flip = _mm_set1_epi16((short)0x8000);
  __m128i st[SW__ZIV], dv[SW__ZIV];
  for (int r = 1; r < nint; r++) {
    st[r] = _mm_set1_epi16((short)((t->start[r] - 1) ^ 0x8000));
    dv[r] = _mm_set1_epi16((short)(t->val[r] - t->val[r - 1]));
  }
  const __m128i v0 = _mm_set1_epi16(t->val[0]);
  size_t x = 0;
  for (; x + 8 <= n; x += 8) {
    const __m128i qv = _mm_xor_si128(_mm_loadu_si128((const __m128i *)(const void *)(q + x)), flip);
    __m128i a = v0;
    for (int r = 1; r < nint; r++)
      a = _mm_add_epi16(a, _mm_and_si128(_mm_cmpgt_epi16(qv, st[r]), dv[r]));
    _mm_storeu_si128((__m128i *)(void *)(z + x), _mm_srai_epi32(_mm_unpacklo_epi16(a, a), 16));
    _mm_storeu_si128((__m128i *)(void *)(z + x + 4), _mm_srai_epi32(_mm_unpackhi_epi16(a, a), 16));
  }
  return x;
}
#endif

/* The interval of sw__ztab that holds code q. */
static inline int
sw__ztab_at(const sw__ztab *t, uint16_t q)
{
  int r = 0;
  while (r + 1 < t->n && q >= t->start[r + 1])
    r++;
  return r;
}

/* The zero runs of one row of codes (sw_classifier.zrun); returns the
 * row's one zero run when every code is in it, else -1.  Two such rows of
 * the same run make a cell row with no stored cell, whose skip bits are
 * then not needed (cthead's air and soft tissue under ct-bone).  The
 * row's smallest and largest codes come first: when one interval of the
 * table holds both, the row is that interval's value throughout. */
int32_t
sw__zrow(const sw_classifier *c, const sw__ztab *t, const uint16_t *q, size_t n, int32_t *z)
{
  const int32_t *zr = c->zrun;
  size_t x = 0;
#if defined(__SSE2__)
  if (t->n > 0 && n >= 8) {
    const __m128i flip = _mm_set1_epi16((short)0x8000);
    __m128i mn = _mm_set1_epi16(INT16_MAX), mx = _mm_set1_epi16(INT16_MIN);
    for (; x + 8 <= n; x += 8) {
      const __m128i qv = _mm_xor_si128(_mm_loadu_si128((const __m128i *)(const void *)(q + x)), flip);
      mn = _mm_min_epi16(mn, qv);
      mx = _mm_max_epi16(mx, qv);
    }
    uint16_t m[2][8], qlo = UINT16_MAX, qhi = 0;
    _mm_storeu_si128((__m128i *)(void *)m[0], _mm_xor_si128(mn, flip));
    _mm_storeu_si128((__m128i *)(void *)m[1], _mm_xor_si128(mx, flip));
    for (int i = 0; i < 8; i++) {
      qlo = m[0][i] < qlo ? m[0][i] : qlo;
      qhi = m[1][i] > qhi ? m[1][i] : qhi;
    }
    for (; x < n; x++) {
      qlo = q[x] < qlo ? q[x] : qlo;
      qhi = q[x] > qhi ? q[x] : qhi;
    }
    const int rlo = sw__ztab_at(t, qlo);
    if (rlo == sw__ztab_at(t, qhi)) {
      const int32_t v = t->val[rlo];
      const __m128i vv = _mm_set1_epi32(v);
      for (x = 0; x + 4 <= n; x += 4)
        _mm_storeu_si128((__m128i *)(void *)(z + x), vv);
      for (; x < n; x++)
        z[x] = v;
      return v >= 0 ? v : -1;
    }
    switch (t->n) {
    case 2: x = sw__zrow8(t, q, n, z, 2); break;
    case 3: x = sw__zrow8(t, q, n, z, 3); break;
    case 4: x = sw__zrow8(t, q, n, z, 4); break;
    case 5: x = sw__zrow8(t, q, n, z, 5); break;
    case 6: x = sw__zrow8(t, q, n, z, 6); break;
    case 7: x = sw__zrow8(t, q, n, z, 7); break;
    default: x = sw__zrow8(t, q, n, z, SW__ZIV); break;
    }
    for (; x < n; x++)
      z[x] = zr[q[x]];
    return -1;   /* two intervals: two zero runs, or one and a stored bin */
  }
#else
  (void)t;
#endif
  int32_t lo = INT32_MAX, hi = INT32_MIN;
  for (; x < n; x++) {
    z[x] = zr[q[x]];
    lo = z[x] < lo ? z[x] : lo;
    hi = z[x] > hi ? z[x] : hi;
  }
  return lo == hi && lo >= 0 ? lo : -1;
}


/* Column x's zero run over its rows zt, zb (and planes, at depth 2): the
 * zero-alpha run of bins that holds all of its codes, or -1. */
static inline int32_t
sw__zcol(const int32_t *const zt[2], const int32_t *const zb[2], int depth, size_t x)
{
  const int32_t z = zt[0][x];
  int same = zb[0][x] == z;
  if (depth == 2)
    same &= (zt[1][x] == z) & (zb[1][x] == z);
  return same ? z : -1;
}

#if defined(__SSE2__)
/* Bits of cells x .. x + 3 (sw__skip_bits_depth), each column's run made
 * from the rows again (not stored and reloaded, which stalls on the
 * store). */
static inline __attribute__((always_inline)) unsigned
sw__skip4(const int32_t *const zt[2], const int32_t *const zb[2], const int depth, size_t x)
{
  __m128i m[2], t[2];
  for (int c = 0; c < 2; c++) {
    const size_t xc = x + (size_t)c;
    t[c] = _mm_loadu_si128((const __m128i *)(const void *)(zt[0] + xc));
    m[c] = _mm_cmpeq_epi32(t[c], _mm_loadu_si128((const __m128i *)(const void *)(zb[0] + xc)));
    if (depth == 2) {
      m[c] = _mm_and_si128(m[c], _mm_cmpeq_epi32(t[c], _mm_loadu_si128((const __m128i *)(const void *)(zt[1] + xc))));
      m[c] = _mm_and_si128(m[c], _mm_cmpeq_epi32(t[c], _mm_loadu_si128((const __m128i *)(const void *)(zb[1] + xc))));
    }
  }
  const __m128i k = _mm_and_si128(_mm_and_si128(m[0], m[1]),
                                  _mm_and_si128(_mm_cmpeq_epi32(t[0], t[1]),
                                                _mm_cmpgt_epi32(t[0], _mm_set1_epi32(-1))));
  return (unsigned)_mm_movemask_ps(_mm_castsi128_ps(k));
}
#endif

/* Which cells of a row are skipped: bit x of sk ((n + 63) / 64 words).
 * Cell x (columns x and x+1; the last cell doubles column n-1) is
 * transparent exactly when both columns sit in one zero run (sw__zcol):
 * then no bin between its smallest and largest code has alpha. */
static inline __attribute__((always_inline)) void
sw__skip_bits_depth(const int32_t *const zt[2], const int32_t *const zb[2], const int depth,
                    size_t n, uint64_t *sk)
{
  memset(sk, 0, (n + 63) / 64 * sizeof *sk);
  size_t x = 0;
#if defined(__SSE2__)
  /* Sixteen cells at a time, then four, the bits gathered in a register:
   * four at a time spent half its instructions on the loop and the word
   * (callgrind: 27 a step on cthead). */
  uint64_t w = 0;
  for (; x + 17 <= n; x += 16) {
    const unsigned b = sw__skip4(zt, zb, depth, x) | sw__skip4(zt, zb, depth, x + 4) << 4 |
                       sw__skip4(zt, zb, depth, x + 8) << 8 | sw__skip4(zt, zb, depth, x + 12) << 12;
    w |= (uint64_t)b << (x & 63);
    if ((x & 63) == 48) {
      sk[x >> 6] = w;
      w = 0;
    }
  }
  for (; x + 5 <= n; x += 4) {
    w |= (uint64_t)sw__skip4(zt, zb, depth, x) << (x & 63);
    if ((x & 63) == 60) {
      sk[x >> 6] = w;
      w = 0;
    }
  }
  if (x & 63)
    sk[x >> 6] = w;
#endif
  for (; x < n; x++) {
    const int32_t a = sw__zcol(zt, zb, depth, x);
    const int32_t b = x + 1 < n ? sw__zcol(zt, zb, depth, x + 1) : a;
    if (a >= 0 && a == b)
      sk[x >> 6] |= (uint64_t)1 << (x & 63);
  }
}

/* The same, compiled once for each depth. */
void
sw__skip_bits(const int32_t *const zt[2], const int32_t *const zb[2], int depth, size_t n,
              uint64_t *sk)
{
  if (depth == 1)
    sw__skip_bits_depth(zt, zb, 1, n, sk);
  else
    sw__skip_bits_depth(zt, zb, 2, n, sk);
}
