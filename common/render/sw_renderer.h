/* sw_renderer.h: the serial (and multithreaded) shear-warp renderer.
 *
 * A renderer binds a volume and a transfer function.  It classifies once
 * (sw_classify.h), builds the run-length encoding of a principal axis the
 * first time a view needs that axis and keeps it, and owns every per-frame
 * buffer (intermediate image, opacity tables, thread scratch), reusing them
 * frame after frame.  The volume must outlive the renderer; the transfer
 * function is copied into the classifier's tables and may be freed.
 */
#ifndef SW_RENDERER_H
#define SW_RENDERER_H

#include <stddef.h>
#include <stdint.h>

#include "sw_camera.h"
#include "sw_classify.h"
#include "sw_composite.h"
#include "sw_factor.h"
#include "sw_image.h"
#include "sw_tf.h"
#include "sw_volume.h"

#define SW_DEFAULT_STOP_ALPHA 0.995

typedef struct sw_render_opts {
  int shade;          /* SCENE.md headlight shading */
  double stop_alpha;  /* early ray termination; 0 means SW_DEFAULT_STOP_ALPHA */
  size_t tf_bins;     /* classification table size; 0 means the default */
  int threads;        /* 0 means all cores */
  double supersample; /* intermediate-image resolution factor; 0 means 1 */
  int substeps;       /* ray samples per slice interval (1 or more; 0 means 1):
                         extra samples interpolate between adjacent slices,
                         as in Shear-Warp Deluxe */
  int mode;           /* sw_mip.h's sw_mode: 0 composites (SCENE.md's optical
                         model); MIP and MinIP keep each pixel's extreme
                         sample (not with shade; stop_alpha is unused) */
} sw_render_opts;

typedef struct sw_render_stats {
  double classify_ms;      /* classifier tables (once) */
  double encode_ms[3];     /* building each axis's encoding (once, lazily) */
  size_t encode_bytes[3];  /* size of each built encoding, 0 if not built */
  size_t encode_cols[3];   /* its stored columns (sw_encoding ncols) */
  /* Last frame: */
  int axis;
  int inter_width, inter_height;
  double factor_ms, composite_ms, warp_ms, total_ms;
  /* The stages overlap across threads (sw_pool_render): composite_ms ends
   * when the last thread leaves the compositing, warp_ms is the rest.
   * idle_ms is the threads' time in the frame's pass not working, summed
   * (sw_pool_timing): late_ms the latest thread's wake-up, wait_ms the
   * warp's waits for scanlines, the rest the threads done before the last. */
  double idle_ms, late_ms, wait_ms;
  /* CPU time of the compositing and the warp, in their busiest thread and
   * in all threads (sw_pool_cpu): with T threads, (factor + the busiest
   * threads') is what a frame would take on T idle cores. */
  double composite_cpu_max_ms, composite_cpu_ms, warp_cpu_max_ms, warp_cpu_ms;
  sw_composite_stats comp;
} sw_render_stats;

typedef struct sw_renderer sw_renderer;

int sw_renderer_create(sw_renderer **out, const sw_volume *vol, const sw_tf *tf,
                       const sw_render_opts *opts, sw_diag *diag);
void sw_renderer_free(sw_renderer *r);   /* accepts NULL */

/* Renders view into *out, creating it (view size, tf channels) when *out is
 * NULL and reusing it when it already has that shape. */
int sw_renderer_render(sw_renderer *r, const sw_view *view, sw_image **out,
                       sw_diag *diag);

/* Builds the encoding for an axis now (renders do it on demand). */
int sw_renderer_prepare_axis(sw_renderer *r, int axis, sw_diag *diag);

const sw_render_stats *sw_renderer_stats(const sw_renderer *r);

/* For the cluster coordinator, which composites elsewhere but factors,
 * encodes and warps here.  The classifier and encodings stay owned by r. */
const sw_classifier *sw_renderer_classifier(const sw_renderer *r);
const sw_volume *sw_renderer_volume(const sw_renderer *r);
const sw_render_opts *sw_renderer_opts(const sw_renderer *r);
int sw_renderer_depth(const sw_renderer *r);
/* The encoding of an axis, built on first use (in MIP and MinIP every cell's,
 * sw_mip_encoding_build). */
int sw_renderer_encoding(sw_renderer *r, int axis, const sw_encoding **out,
                         sw_diag *diag);
/* Factors a view as render does; place receives f->n[2] slice placements
 * (the caller provides room for the largest dimension of the volume, or
 * passes NULL). */
int sw_renderer_factor(const sw_renderer *r, const sw_view *view, sw_factor *f,
                       sw_slice_place *place, sw_diag *diag);
/* Warps an intermediate image of f into *out (created or reused as render
 * does), with r's threads. */
int sw_renderer_warp(sw_renderer *r, const sw_view *view, const sw_factor *f,
                     const float *inter, sw_image **out, sw_diag *diag);
int sw_renderer_threads(const sw_renderer *r);

#endif
