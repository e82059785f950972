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

/* Warps the whole final image from the intermediate image. */
void sw_pool_warp(sw_pool *p, const sw_factor *f, const float *inter,
                  int channels, sw_image *out);

/* The CPU time the last composite (warp 0) or warp (warp 1) pass took in
 * its busiest thread and in all of them (CLOCK_THREAD_CPUTIME_ID): the
 * balance between threads, which load from other processes disturbs less
 * than wall times. */
void sw_pool_cpu(const sw_pool *p, int warp, double *max_ms, double *sum_ms);

#endif
