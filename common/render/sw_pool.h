/* sw_pool.h: the threads of one process, for compositing and warping.
 *
 * A pool owns per-thread compositing scratch, grown on demand and kept, and
 * splits scanlines over its threads in blocks taken from a shared counter.
 * Scanlines are independent, so the result does not depend on the thread
 * count, bit for bit.  Its threads start on the first pass that needs them
 * and wait between passes; sw_pool_free ends them.  A pool is used by one
 * thread at a time.  Used by the serial renderer and by cluster workers.
 */
#ifndef SW_POOL_H
#define SW_POOL_H

#include "sw_composite.h"
#include "sw_error.h"
#include "sw_factor.h"
#include "sw_image.h"

typedef struct sw_pool sw_pool;

/* threads <= 0 means all cores. */
int sw_pool_create(sw_pool **out, int threads, sw_diag *diag);
void sw_pool_free(sw_pool *p);   /* accepts NULL */
int sw_pool_threads(const sw_pool *p);

/* Composites scanlines [v0, v1) of job into inter (and alpha, if not NULL),
 * row v at inter + v * width * channels; *st receives the summed counts. */
int sw_pool_composite(sw_pool *p, const sw_composite_job *job, int v0, int v1,
                      float *inter, float *alpha, sw_composite_stats *st,
                      sw_diag *diag);

/* A whole frame in one pass: composites scanlines [0, job->f->height) of
 * job into inter and warps all of out from them.  A thread that finds no
 * scanline block left warps final rows whose intermediate rows are all
 * composited (rows in the order their scanlines are composited), so the
 * stages' tails overlap and the threads do not meet in between.  The
 * image is sw_pool_composite's then sw_pool_warp's, bit for bit. */
int sw_pool_render(sw_pool *p, const sw_composite_job *job, float *inter, sw_image *out,
                   sw_composite_stats *st, sw_diag *diag);

/* A pass comes soon (the caller is setting up a frame): threads that sleep
 * wake now and spin for it a little, so that their wake-up overlaps the
 * set-up instead of delaying the pass. */
void sw_pool_wake(sw_pool *p);

/* Warps the whole final image from the intermediate image. */
void sw_pool_warp(sw_pool *p, const sw_factor *f, const float *inter,
                  int channels, sw_image *out);

/* The CPU time the last composite (warp 0) or warp (warp 1) pass took in
 * its busiest thread and in all of them (CLOCK_THREAD_CPUTIME_ID): the
 * balance between threads, which load from other processes disturbs less
 * than wall times. */
void sw_pool_cpu(const sw_pool *p, int warp, double *max_ms, double *sum_ms);

/* Where the last pass's wall time went (sw_now_ms), to find the time the
 * threads spent not working; each sum is over the threads that took part. */
typedef struct sw_pool_timing {
  int threads;          /* that took part, the caller's included */
  double wall_ms;       /* dispatch to the caller's return */
  double composite_ms;  /* dispatch until the last thread left the compositing */
  double late_ms;       /* the latest thread's start after dispatch: a wake-up */
  double wait_ms;       /* warp blocks waiting for their scanlines, summed */
  double idle_ms;       /* not working, summed: late, waiting, and done before the end */
} sw_pool_timing;

const sw_pool_timing *sw_pool_last_timing(const sw_pool *p);

#endif
