/* composite_simd.h: the vector span kernel, private to composite_avx2.c and
 * composite_avx512.c, written once over the lane macros those files define
 * (SW__L lanes; sw__vf, sw__vi, sw__vm for floats, ints and lane masks).
 *
 * It takes a scanline's open pixels SW__L at a time, from the first open
 * one on: the lanes' cells and weights, their codes (loaded, or gathered
 * where the run's end or a finer intermediate image breaks the pattern),
 * the bilinear sample, the table, the shading and the compositing, each
 * lane doing exactly the operations of sw__span_scalar in its order (no
 * fused multiply-add, no reassociation), so the image is the same bit for
 * bit.  Depth 2 (substeps) goes to sw__span_scalar.
 *
 * A file may include it more than once, at different widths: each
 * inclusion's functions are named by SW__V(name) (the name itself when the
 * includer leaves SW__V undefined), and the lane macros are the ones
 * defined at that point.  composite_avx512.c includes an 8-lane copy
 * (AVX-512VL) as sw__v_group_8 and then the 16-lane one with SW__NARROW
 * defined: a group with at most 8 pixels of its run left (short runs: the
 * shell of a bone) goes to the narrow copy, which on this CPU does half
 * the work (a 512-bit operation costs two 256-bit ones) for the same
 * result bit for bit.  Choosing it whenever the open lanes fit in 8 did
 * not pay on the soft-tissue scenes (README "Issue 13: the shaded sample").
 */
#include "composite_int.h"

#ifndef SW__V
#define SW__V(name) name
#endif
#ifndef SW__SHADE_TAB1
#define SW__SHADE_TAB1 0
#endif
#ifndef SW__TAB_LANES
#error "composite_simd.h: define SW__TAB_LANES first"
#endif
#ifndef SW__SHADE_TAB3
#define SW__SHADE_TAB3 0
#endif

/* SW__TAB_LANES (every width has one) loads the lanes' whole table
 * entries.  Shaded, a width gathers them as needed (the alphas, then the
 * colours of the lanes with alpha) unless its includer sets SW__SHADE_TAB1
 * (gray) or SW__SHADE_TAB3 (colour) to 1, where the whole entries cost
 * less (measured: README "Issue 13: the shaded sample"). */

/* The direction code's unit-L1 vector (sw_grad_decode, lane by lane). */
SW__INLINE void
SW__V(sw__v_decode)(sw__vi code, sw__vf *vx, sw__vf *vy, sw__vf *vz)
{
  const sw__vf k = SW__F1(1.0f / 127.5f), one = SW__F1(1.0f), zero = SW__F1(0.0f);
  const sw__vi sign = SW__I1(INT32_MIN);
  sw__vf u = SW__SUB(SW__MUL(SW__CVT_IF(SW__IAND(code, SW__I1(255))), k), one);
  sw__vf w = SW__SUB(SW__MUL(SW__CVT_IF(SW__ISRL(code, 8)), k), one);
  sw__vf au = SW__ABS(u), aw = SW__ABS(w);
  sw__vf z = SW__SUB(SW__SUB(one, au), aw);
  sw__vf nz = SW__NEG(z);
  sw__vf t = SW__SEL(SW__GT(nz, zero), zero, nz);
  *vx = SW__AS_F(SW__IOR(SW__AS_I(SW__SUB(au, t)), SW__IAND(SW__AS_I(u), sign)));
  *vy = SW__AS_F(SW__IOR(SW__AS_I(SW__SUB(aw, t)), SW__IAND(SW__AS_I(w), sign)));
  *vz = z;
}

/* sw_grad_len[l] for length codes l (0..255) without a gather: code l is
 * 2^((l >> 3) - 12) times code 96 + (l & 7)'s length (a power of two
 * scales exactly), so its bits are that mantissa under the exponent
 * (l >> 3) + 115; code 0 is 0.  `mant` holds the mantissas' bits of codes
 * 96, 97, ... lane by lane (the permutes read an index's low bits, and
 * lanes 8..15 repeat lanes 0..7: codes 104.. are codes 96.. doubled). */
SW__INLINE sw__vf
SW__V(sw__v_len)(sw__vi l, sw__vi mant)
{
  const sw__vi bits = SW__IOR(SW__PERM_I(mant, l), SW__ISLL(SW__IADD(SW__ISRL(l, 3), SW__I1(115)), 23));
  return SW__SEL(SW__IEQ(l, SW__I1(0)), SW__AS_F(bits), SW__F1(0.0f));
}

/* One corner's gradient, weighted, added to g (sw__grad_add). */
SW__INLINE void
SW__V(sw__v_grad_add)(sw__vf g[3], sw__vi n, sw__vi l, sw__vi mant, float w)
{
  sw__vf vx, vy, vz;
  SW__V(sw__v_decode)(n, &vx, &vy, &vz);
  const sw__vf s = SW__MUL(SW__F1(w), SW__V(sw__v_len)(l, mant));
  g[0] = SW__ADD(g[0], SW__MUL(s, vx));
  g[1] = SW__ADD(g[1], SW__MUL(s, vy));
  g[2] = SW__ADD(g[2], SW__MUL(s, vz));
}

/* Columns' gradients from their top and bottom directions and lengths
 * (sw__col_grad at depth 1), a column a lane. */
SW__INLINE void
SW__V(sw__v_col_grad)(sw__vf g[3], sw__vi nt, sw__vi nb, sw__vi lt, sw__vi lb, const float gw[4])
{
  const sw__vi mant = SW__IAND(SW__AS_I(SW__LOAD_F(sw_grad_len + 96)), SW__I1(0x7fffff));
  g[0] = g[1] = g[2] = SW__F1(0.0f);
  SW__V(sw__v_grad_add)(g, nt, lt, mant, gw[0]);
  SW__V(sw__v_grad_add)(g, nb, lb, mant, gw[1]);
}

/* A side's window columns lanes: the SW__L codes (or gradient codes) from p,
 * masked to the first n (m: SW__MFIRST(n)), the rest 0. */
SW__INLINE void
SW__V(sw__v_col_win)(const sw__span *s, int side, long rf, sw__vm m, long n, sw__vi *nv, sw__vi *lv)
{
  *nv = SW__LOAD_C16(m, s->norm[side] + rf, n);
  *lv = SW__LOAD_C8(m, s->glen[side] + rf, n);
}

/* The headlight factor (sw__shade_factor). */
SW__INLINE sw__vf
SW__V(sw__v_shade)(const sw__vf g0[3], const sw__vf g1[3], sw__vf wi, const float eye[3])
{
  const sw__vf gx = SW__ADD(g0[0], SW__MUL(wi, SW__SUB(g1[0], g0[0])));
  const sw__vf gy = SW__ADD(g0[1], SW__MUL(wi, SW__SUB(g1[1], g0[1])));
  const sw__vf gz = SW__ADD(g0[2], SW__MUL(wi, SW__SUB(g1[2], g0[2])));
  const sw__vf len2 = SW__ADD(SW__ADD(SW__MUL(gx, gx), SW__MUL(gy, gy)), SW__MUL(gz, gz));
  const sw__vf dot = SW__ADD(SW__ADD(SW__MUL(gx, SW__F1(eye[0])), SW__MUL(gy, SW__F1(eye[1]))),
                             SW__MUL(gz, SW__F1(eye[2])));
  /* sw__rsqrt: the estimate from the bits, one Newton step. */
  const sw__vf y = SW__AS_F(SW__ISUB(SW__I1(0x5f375a86), SW__ISRL(SW__AS_I(len2), 1)));
  const sw__vf h = SW__MUL(SW__F1(0.5f), len2);
  const sw__vf r = SW__MUL(y, SW__SUB(SW__F1(1.5f), SW__MUL(SW__MUL(h, y), y)));
  const sw__vf fac = SW__ADD(SW__F1(0.3f), SW__MUL(SW__MUL(SW__F1(0.7f), SW__ABS(dot)), r));
  return SW__SEL(SW__GT(len2, SW__F1(1e-30f)), SW__F1(1.0f), fac);
}

/* The lanes of a window of two vectors: lane k gets lane idx[k] of a (idx
 * < SW__L) or of b (idx >= SW__L); b only when `two`, else idx < SW__L. */
SW__INLINE sw__vi
SW__V(sw__v_pick_i)(sw__vi a, sw__vi b, int two, sw__vi idx)
{
  return two ? SW__PERM2_I(a, b, idx) : SW__PERM_I(a, idx);
}

SW__INLINE sw__vf
SW__V(sw__v_pick)(sw__vf a, sw__vf b, int two, sw__vi idx)
{
  return two ? SW__PERM2(a, b, idx) : SW__PERM(a, idx);
}

/* The gradients of a window vector: the SW__L columns from column rf of
 * the span's run (rf -1: none).  A group whose window reads two vectors
 * leaves its second here, and the next group of the span, when its window
 * starts there (one pixel a voxel, the next SW__L pixels open), takes it
 * as its first instead of decoding it again: the same columns under the
 * same mask, so the same floats. */
typedef struct {
  long rf;
  sw__vf g[3];
} SW__V(sw__wgrad);

/* Lanes u .. u + SW__L - 1 of the span, the open ones in lm (lane 0 is
 * one); full when all SW__L lie in the run; wg the span's kept window
 * vector (above).
 *
 * The lanes' cells ascend from lane 0's, so the columns they read are a
 * window of the run's: columns rf .. rf + 2 SW__L - 1 at most (one
 * intermediate pixel per voxel or more: rf .. rf + SW__L at most).  The
 * window of each side (top, bottom) is loaded a vector at a time (masked
 * to the run's columns) and each lane picks its two columns from it by a
 * permute, instead of
 * gathering them; shaded, each column's gradient is decoded once in the
 * window and picked the same way, where lanes decoded both of theirs (two
 * decodes a lane instead of four; the gathers were most of the shaded
 * sample's cost).  The columns' values are the same as the gathers', so
 * the image is too. */
SW__INLINE void
SW__V(sw__v_group)(sw__span *s, long u, unsigned lm, int full, SW__V(sw__wgrad) *wg, const int CH,
                   const int SHADE)
{
  const sw__vm am = SW__MFROM(lm);
  const sw__vi lane = SW__IOTA;
  sw__vi rel;   /* the lanes' cells, from the run's first */
  sw__vf wi;
  const int lastl = 31 - __builtin_clz(lm);
  long rf, rl;   /* lane 0's left column, the last open lane's right one */
  if (s->unit) {
    rf = u + s->ubase - s->c0;
    rel = SW__IADD(SW__I1((int)rf), lane);
    wi = SW__F1(s->uw);
    rl = rf + lastl + 1;
  } else {
    SW__POS(s, u, &rel, &wi);
    int32_t r[SW__L];
    SW__STORE_I(r, rel);
    rf = r[0];
    rl = (long)r[lastl] + 1;
  }
  if (rl - rf >= 2 * SW__L) {
    /* Finer than a voxel a pixel: the lanes' columns span more than the
     * window (not from the renderer's own factors, which keep at least one
     * pixel a voxel). */
    sw__gcache gk = { -2, { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f } };
    for (unsigned b = lm; b; b &= b - 1)
      sw__pixel_scalar(s, u + __builtin_ctz(b), &gk, CH, SHADE, 1);
    return;
  }
  /* The run's columns from rf: the span reads up to column c1 - c0 + 1. */
  const long nwin = s->c1 - s->c0 + 2 - rf;
  const int two = rl - rf >= SW__L;
  const sw__vm ma = SW__MFIRST(nwin);
  const sw__vm mb = SW__MFIRST(nwin - SW__L);
  const sw__vi wr = SW__ISUB(rel, SW__I1((int)rf));   /* the lanes' left columns in the window */
  const sw__vi wr1 = SW__IADD(wr, SW__I1(1));
  sw__vi xta = SW__LOAD_C16(ma, s->col[0] + rf, nwin), xba = SW__LOAD_C16(ma, s->col[1] + rf, nwin);
  sw__vi xtb = xta, xbb = xba;
  if (two) {
    xtb = SW__LOAD_C16(mb, s->col[0] + rf + SW__L, nwin - SW__L);
    xbb = SW__LOAD_C16(mb, s->col[1] + rf + SW__L, nwin - SW__L);
  }
  /* The lanes' left (0) and right (1) columns, top and bottom. */
  const sw__vf t0 = SW__CVT_IF(SW__V(sw__v_pick_i)(xta, xtb, two, wr));
  const sw__vf b0 = SW__CVT_IF(SW__V(sw__v_pick_i)(xba, xbb, two, wr));
  const sw__vf t1 = SW__CVT_IF(SW__V(sw__v_pick_i)(xta, xtb, two, wr1));
  const sw__vf b1 = SW__CVT_IF(SW__V(sw__v_pick_i)(xba, xbb, two, wr1));
  const sw__vf top = SW__ADD(t0, SW__MUL(wi, SW__SUB(t1, t0)));
  const sw__vf bot = SW__ADD(b0, SW__MUL(wi, SW__SUB(b1, b0)));
  const sw__vf q = SW__ADD(top, SW__MUL(SW__F1(s->wj), SW__SUB(bot, top)));
  const sw__vi idx = SW__IMUL(SW__CVTT_FI(SW__ADD(SW__MUL(q, SW__F1(s->tscale)), SW__F1(0.5f))),
                              SW__I1(1 + CH));
  /* The lanes' whole entries at once (SW__TAB_LANES), or shaded, where the
   * width gathers, as needed.  Gray, a bin's alpha and colour are
   * neighbours: where the kernel has SW__GATHER_AC they come in one 64-bit
   * gather a lane (the gathers' latency was most of a group's wait once
   * its codes were prefetched). */
  sw__vf te[4];
  sw__vf a, col1 = SW__F1(0.0f);
#ifdef SW__GATHER_AC
  const int gac = CH == 1;
#else
  const int gac = 0;
#endif
  const int whole = !SHADE || (CH == 1 ? SW__SHADE_TAB1 : SW__SHADE_TAB3);
  if (whole) {
    SW__TAB_LANES(s->tab, idx, am, CH, te);
    a = te[0];
    col1 = te[1];
  } else {
#ifdef SW__GATHER_AC
    if (gac)
      SW__GATHER_AC(am, s->tab, idx, &a, &col1);
    else
#endif
      a = SW__GATHER_F(am, s->tab, idx, 4);
  }
  const sw__vm cm = SW__MAND(am, SW__GT(a, SW__F1(0.0f)));
  s->samples += (uint64_t)__builtin_popcount(lm);
  const unsigned cbits = SW__MBITS(cm);
  s->composited += (uint64_t)__builtin_popcount(cbits);
  /* Unshaded, every open lane composites (a zero alpha adds zeros, as in
   * the scalar loop); shaded, only the lanes with alpha. */
  const sw__vm um = SHADE ? cm : am;
  const unsigned ubits = SHADE ? cbits : lm;
  if (ubits == 0)
    return;
  float *A = s->A + u;
  const sw__vf A0 = full ? SW__LOAD_F(A) : SW__LOAD_F_M(am, A);
  const sw__vf T = SW__SUB(SW__F1(1.0f), A0);
  sw__vf fac = SW__F1(1.0f);
  if (SHADE) {
    sw__vf ga[3], gb[3], g0[3], g1[3];
    sw__vi nt, nb, lt, lb;
    if (wg->rf == rf) {
      ga[0] = wg->g[0];
      ga[1] = wg->g[1];
      ga[2] = wg->g[2];
    } else {
      SW__V(sw__v_col_win)(s, 0, rf, ma, nwin, &nt, &lt);
      SW__V(sw__v_col_win)(s, 1, rf, ma, nwin, &nb, &lb);
      SW__V(sw__v_col_grad)(ga, nt, nb, lt, lb, s->gw);
    }
    if (two) {
      SW__V(sw__v_col_win)(s, 0, rf + SW__L, mb, nwin - SW__L, &nt, &lt);
      SW__V(sw__v_col_win)(s, 1, rf + SW__L, mb, nwin - SW__L, &nb, &lb);
      SW__V(sw__v_col_grad)(gb, nt, nb, lt, lb, s->gw);
      wg->rf = rf + SW__L;
      wg->g[0] = gb[0];
      wg->g[1] = gb[1];
      wg->g[2] = gb[2];
    } else {
      gb[0] = gb[1] = gb[2] = ga[0];
    }
    for (int c = 0; c < 3; c++) {
      g0[c] = SW__V(sw__v_pick)(ga[c], gb[c], two, wr);
      g1[c] = SW__V(sw__v_pick)(ga[c], gb[c], two, wr1);
    }
    fac = SW__V(sw__v_shade)(g0, g1, wi, s->eye);
  }
  if (CH == 1) {
    if (!whole && !gac)
      col1 = SW__GATHER_F(um, s->tab, SW__IADD(idx, SW__I1(1)), 4);
    sw__vf add = SW__MUL(T, col1);
    if (SHADE)
      add = SW__MUL(add, fac);
    float *C = s->C + u;
    if (full) {
      const sw__vf C0 = SW__LOAD_F(C);
      SW__STORE_F(C, SW__SEL(um, C0, SW__ADD(C0, add)));
    } else {
      SW__STORE_F_M(um, C, SW__ADD(SW__LOAD_F_M(um, C), add));
    }
  } else {
    /* Colour is interleaved in the image: the lanes' three terms are
     * interleaved the same way (vector k of the 3 * SW__L floats holds
     * float n = SW__L * k + p at p, pixel n / 3, channel n % 3) and added to
     * the pixels' floats. */
    sw__vf add[3];
    for (int ch = 0; ch < 3; ch++) {
      add[ch] = SW__MUL(T, !whole ? SW__GATHER_F(um, s->tab, SW__IADD(idx, SW__I1(1 + ch)), 4)
                                  : te[1 + ch]);
      if (SHADE)
        add[ch] = SW__MUL(add[ch], fac);
    }
    float *C = s->C + (size_t)u * 3;
    for (int k = 0; k < 3; k++) {
      const sw__vi n = SW__IADD(lane, SW__I1(SW__L * k));
      const sw__vi px = SW__ISRL(SW__IMUL(n, SW__I1(43691)), 17);   /* n / 3 */
      const sw__vi ch = SW__ISUB(n, SW__IMUL(px, SW__I1(3)));
      sw__vf v = SW__PERM(add[0], px);
      v = SW__SEL(SW__IEQ(ch, SW__I1(1)), v, SW__PERM(add[1], px));
      v = SW__SEL(SW__IEQ(ch, SW__I1(2)), v, SW__PERM(add[2], px));
      const sw__vm fm = SW__MPERM(um, px);
      float *Ck = C + SW__L * k;
      if (full) {
        const sw__vf C0 = SW__LOAD_F(Ck);
        SW__STORE_F(Ck, SW__SEL(fm, C0, SW__ADD(C0, v)));
      } else {
        SW__STORE_F_M(fm, Ck, SW__ADD(SW__LOAD_F_M(fm, Ck), v));
      }
    }
  }
  const sw__vf A1 = SW__ADD(A0, SW__MUL(T, a));
  if (full)
    SW__STORE_F(A, SW__SEL(um, A0, A1));
  else
    SW__STORE_F_M(um, A, A1);
  const unsigned tb = SW__MBITS(SW__MAND(um, SW__GE(A1, SW__F1(s->stop))));
  if (tb) {
    const unsigned sh = (unsigned)(u & 63);
    s->open[u >> 6] &= ~((uint64_t)tb << sh);
    if (sh + SW__L > 64)
      s->open[(u >> 6) + 1] &= ~((uint64_t)tb >> (64 - sh));
    s->opaque += (uint64_t)__builtin_popcount(tb);
  }
}

SW__INLINE void
SW__V(sw__span_vec)(sw__span *s, long ua, long ub, const int CH, const int SHADE, const int DEPTH)
{
  if (DEPTH != 1) {
    sw__span_scalar(s, ua, ub, CH, SHADE, DEPTH);
    return;
  }
  /* The span's open bits are read from two words kept in registers (cw,
   * word w, and nx, word w + 1), loaded before any group of the span wrote
   * them, not from the bitmap itself: a group clears the bits of its own
   * lanes there, and the next group's read of that word waited for the
   * store, which waits for the group's table loads and compositing, so the
   * groups of a run went one after another.  The words' stale bits are
   * those of pixels before u, which every use masks off. */
  const long wend = ub >> 6;
  long w = ua >> 6, u = ua;
  uint64_t cw = s->open[w], nx = w < wend ? s->open[w + 1] : 0;
  SW__V(sw__wgrad) wg = { -1, { SW__F1(0.0f), SW__F1(0.0f), SW__F1(0.0f) } };
  for (;;) {
    /* The next open pixel, a word at a time. */
    uint64_t m = cw & (~(uint64_t)0 << (u & 63));
    while (m == 0) {
      if (++w > wend)
        return;
      cw = nx;
      nx = w < wend ? s->open[w + 1] : 0;
      m = cw;
    }
    u = w * 64 + __builtin_ctzll(m);
    if (u > ub)
      return;
    const long n = ub - u + 1;
    const unsigned sh = (unsigned)(u & 63);
    /* The lanes' bits without a branch (the two that were here were a
     * fifth of the frame's mispredicts, README "Issue 13: where it
     * stands"): the next word's are shifted in whether or not the group
     * reaches it (past ub they are 0 or cleared by the mask below), and
     * the mask of the first n lanes is a bzhi. */
    const uint64_t bits = (cw >> sh) | ((nx << 1) << (63 - sh));
    const int full = n >= SW__L;
    const unsigned lm = _bzhi_u32((unsigned)bits & SW__LMASK, (unsigned)(full ? SW__L : n));
    if (__builtin_popcount(lm) < SW__MIN_LANES) {
      /* A few pixels left open (the edges of opaque surfaces): one at a
       * time costs less than a vector of lanes that are mostly off. */
      sw__gcache gk = { -2, { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f } };
      for (unsigned b = lm; b; b &= b - 1)
        sw__pixel_scalar(s, u + __builtin_ctz(b), &gk, CH, SHADE, 1);
#ifdef SW__NARROW
    } else if (n <= 8) {
      /* The span's last group: nothing to keep. */
      sw__wgrad_8 wg8 = { -1, { _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps() } };
      sw__v_group_8(s, u, lm, n >= 8, &wg8, CH, SHADE);
#endif
    } else {
      SW__V(sw__v_group)(s, u, lm, full, &wg, CH, SHADE);
    }
    u += SW__L;
    if (u > ub)
      return;
    if ((u >> 6) != w) {   /* SW__L <= 64: one word on at most */
      w++;
      cw = nx;
      nx = w < wend ? s->open[w + 1] : 0;
    }
  }
}

#undef SW__V
#undef SW__SHADE_TAB1
#undef SW__SHADE_TAB3
