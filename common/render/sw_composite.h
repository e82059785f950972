/* sw_composite.h: compositing slices into intermediate-image scanlines, and
 * the 2D warp into the final image.
 *
 * A job describes one frame: the encoding of its principal axis, the view's
 * factorization and per-slice placements, and the opacity-corrected tables.
 * sw_composite_rows renders intermediate scanlines [v0, v1) front to back
 * through every slice; scanlines are independent, which is what lets threads
 * and cluster workers split a frame into strips that are only merged.  The
 * caller owns every buffer; nothing here allocates.
 *
 * The loop runs a portable kernel or a vector one (AVX2, AVX-512), chosen
 * once per process from what the CPU has; every kernel gives the same image
 * bit for bit, so serial, threaded and cluster frames agree whichever runs
 * where.  SHEARWARP_SIMD=portable (or avx2, avx512) in the environment
 * forces one (an unknown or unavailable name gives the portable one).
 */
#ifndef SW_COMPOSITE_H
#define SW_COMPOSITE_H

#include <math.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_factor.h"
#include "sw_image.h"

typedef struct sw_composite_job {
  const sw_encoding *enc;
  const sw_factor *f;
  const sw_slice_place *place;  /* f->n[2] entries, by slice index */
  const float *tab_full;        /* bins * (1 + channels): alpha_D, alpha_D * colour,
                                   D the world distance between two samples */
  const float *tab_half;        /* the same for half a step (first and last sample) */
  int channels;
  int shade;
  int substeps;                 /* samples per slab (depth-2 encodings), >= 1 */
  float tscale;                 /* classifier's bins per code */
  float stop_alpha;             /* early ray termination */
  float eye[3];                 /* toward the eye, world space */
  /* Partial renders (cluster methods m1/m2): only layers (slices, or slabs)
   * with index in [layer_lo, layer_hi) are composited; layer_hi == 0 means
   * all.  The ray's end samples keep their half weight only at the volume's
   * own ends, so partial images composited with "over" in depth order give
   * the full image (with stop_alpha = 1). */
  size_t layer_lo, layer_hi;
  /* Partial renders of cluster method m2: only cell rows j in [row_lo,
   * row_hi) of every layer; row_hi == 0 means all. */
  size_t row_lo, row_hi;
  /* Projection mode (sw_mip.h's sw_mode): 0 composites; MIP and MinIP are
   * sw_mip_rows' (sw_pool_composite dispatches), with tab_full its table. */
  int mode;
  /* Clip planes (sw_clip.h), nclip of them: a sample of slice position
   * kpos (render index along k, fractional between slices) at pixel (u, v)
   * is kept iff clip[p][0] u + clip[p][1] v + clip[p][2] kpos + clip[p][3]
   * >= 0 for every p.  sw_frame_prepare fills them. */
  int nclip;
  double clip[SW_CLIP_MAX][4];
  /* Where enc's rows hold anything (sw_rowext.h), or NULL: the walk then
   * reads it from the rows, to the same image. */
  const struct sw_rowext *ext;
} sw_composite_job;

/* The cell c0..c1 (a run's cells) that intermediate pixel u reads when it
 * lies at index u * inv0 + o0, and its weight *wi, clamped to the run at
 * its ends (rounding).  Shared by the compositing and the MIP loops, so
 * that both modes sample alike. */
static inline long
sw_composite_cell(double inv0, double o0, long c0, long c1, long u, float *wi)
{
  double x = (double)u * inv0 + o0;
  long c = (long)(x + SW_FACTOR_SNAP + 1.0) - 1;
  if (c < c0)
    c = c0;
  else if (c > c1)
    c = c1;
  double wd = x - (double)c;
  *wi = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
  return c;
}

/* Clip planes: the pixels [*ua, *ub] (within [0, W - 1]) of scanline v in
 * the sample plane at kpos whose sample point is in every kept half-space
 * (the job's clip); 0 when there are none.  Shared by the compositing
 * loop and the MIP loop, so that both keep the same samples. */
static inline int
sw_composite_clip_span(const sw_composite_job *job, long v, double kpos, long W, long *ua,
                       long *ub)
{
  double lo = 0.0, hi = (double)(W - 1);
  for (int i = 0; i < job->nclip; i++) {
    const double *c = job->clip[i];
    const double b = c[1] * (double)v + c[2] * kpos + c[3];
    if (c[0] > 0.0)
      lo = fmax(lo, -b / c[0]);
    else if (c[0] < 0.0)
      hi = fmin(hi, -b / c[0]);
    else if (b < 0.0)
      return 0;
  }
  if (!(lo <= hi))
    return 0;
  *ua = (long)ceil(lo);   /* lo, hi lie in [0, W - 1]: exact */
  *ub = (long)floor(hi);
  return *ua <= *ub;
}

typedef struct sw_composite_stats {
  uint64_t run_pixels;   /* samples in the non-transparent runs the walk reached: without
                            early termination (stop_alpha > 1) every run's, which is
                            sw_partition_costs'; with it, a block of scanlines stops once
                            all its rays have terminated, and runs and rows over closed
                            pixels are passed uncounted */
  uint64_t samples;      /* of those, samples resampled and looked up (the rest hit opaque pixels) */
  uint64_t composited;   /* of those, non-transparent ones composited */
  uint64_t opaque_rays;  /* intermediate pixels that reached stop_alpha */
} sw_composite_stats;

/* Scanlines are composited in blocks of this many, layer by layer. */
#define SW_COMPOSITE_BLOCK 8

/* Scratch for one thread, for a block of scanlines. */
typedef struct sw_composite_scratch {
  float *alpha;     /* SW_COMPOSITE_BLOCK * width */
  uint32_t *next;   /* SW_COMPOSITE_BLOCK * (width + 1), 8-byte aligned (malloc'd): the
                       scanlines' bitmaps of open pixels */
} sw_composite_scratch;

/* The compositing kernels, by instruction set. */
typedef enum sw_composite_isa {
  SW_COMPOSITE_PORTABLE = 0,
  SW_COMPOSITE_AVX2,
  SW_COMPOSITE_AVX512,   /* F, BW, VL, DQ */
  SW_COMPOSITE_ISA_LAST
} sw_composite_isa;

/* Vector kernels exist on x86-64 builds only. */
#if defined(__x86_64__) && defined(__GNUC__)
#define SW_COMPOSITE_X86 1
#else
#define SW_COMPOSITE_X86 0
#endif

/* True when this build and CPU can run the kernel. */
int sw_composite_isa_available(sw_composite_isa isa);
/* The kernel in use: SHEARWARP_SIMD's, else the widest available. */
sw_composite_isa sw_composite_isa_get(void);
/* Uses isa from now on, in the whole process (tests and measurements);
 * SW_EUNSUPPORTED when it is not available. */
int sw_composite_isa_set(sw_composite_isa isa);
const char *sw_composite_isa_name(sw_composite_isa isa);   /* "portable", "avx2", "avx512" */

/* Renders scanlines [v0, v1) into inter (width * height * channels floats,
 * row v at inter + v * width * channels), overwriting them; when alpha is
 * not NULL it receives each pixel's accumulated opacity (width * height). */
void sw_composite_rows(const sw_composite_job *job, int v0, int v1, float *inter,
                       float *alpha, sw_composite_scratch *scratch,
                       sw_composite_stats *st);

/* Warps rows [y0, y1) of the final image from the intermediate image.
 * Bilinear, in the scalar formula's operations and order in every path
 * (SSE2 lanes on x86-64 for 1 and 3 channels), so the image is the same bit
 * for bit on every build and CPU; tests/test_warp.c holds that formula. */
void sw_warp_rows(const sw_factor *f, const float *inter, int channels,
                  sw_image *out, int y0, int y1);
/* The same for only the pixels of rows [y0, y1) whose bilinear footprint
 * starts on an intermediate row in [lo, hi] (floor of its v, clamped to
 * [-2, height + 1]; it also reads the row below): each is given exactly
 * the value sw_warp_rows gives it, so a final image can be warped piece by
 * piece as the intermediate rows come in. */
void sw_warp_rows_reading(const sw_factor *f, const float *inter, int channels,
                          sw_image *out, int y0, int y1, long lo, long hi);

#endif
