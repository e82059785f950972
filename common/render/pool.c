/* pool.c: compositing and warping over the threads of one process. */
#include "sw_pool.h"
#include "sw_mip.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define SW__POOL_MAX_THREADS 64
#define SW__WARP_ROWS 16

struct sw_pool {
  int threads;
  float *alpha;       /* threads * cap */
  uint32_t *next;     /* threads * cap */
  size_t cap;         /* per thread, in entries */
};

int
sw_pool_create(sw_pool **out, int threads, sw_diag *diag)
{
  *out = NULL;
  if (threads <= 0) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    threads = n > 0 ? (int)n : 1;
  }
  if (threads > SW__POOL_MAX_THREADS)
    threads = SW__POOL_MAX_THREADS;
  sw_pool *p = calloc(1, sizeof *p);
  if (p == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory");
  p->threads = threads;
  *out = p;
  return 0;
}

void
sw_pool_free(sw_pool *p)
{
  if (p == NULL)
    return;
  free(p->alpha);
  free(p->next);
  free(p);
}

int
sw_pool_threads(const sw_pool *p)
{
  return p->threads;
}

/* One parallel pass: each thread takes blocks of rows from a shared counter. */
typedef struct {
  sw_pool *pool;
  const sw_composite_job *job;   /* NULL for a warp */
  const sw_factor *f;
  const float *inter_in;
  float *inter, *alpha;
  int channels;
  sw_image *out;
  int v1, block;
  atomic_int next_row;
  sw_composite_stats st[SW__POOL_MAX_THREADS];
} sw__pass;

typedef struct {
  sw__pass *pass;
  int id;
} sw__pass_arg;

static void *
sw__pass_run(void *arg)
{
  sw__pass_arg *pa = arg;
  sw__pass *ps = pa->pass;
  sw_composite_scratch scr = {
    ps->pool->alpha ? ps->pool->alpha + (size_t)pa->id * ps->pool->cap : NULL,
    ps->pool->next ? ps->pool->next + (size_t)pa->id * ps->pool->cap : NULL,
  };
  for (;;) {
    int v0 = atomic_fetch_add(&ps->next_row, ps->block);
    if (v0 >= ps->v1)
      break;
    int v1 = v0 + ps->block < ps->v1 ? v0 + ps->block : ps->v1;
    if (ps->job != NULL && ps->job->mode != SW_MODE_COMPOSITE)
      sw_mip_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->st[pa->id]);
    else if (ps->job != NULL)
      sw_composite_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->st[pa->id]);
    else
      sw_warp_rows(ps->f, ps->inter_in, ps->channels, ps->out, v0, v1);
  }
  return NULL;
}

static void
sw__pass_go(sw__pass *ps, int v0, int nthreads)
{
  atomic_init(&ps->next_row, v0);
  sw__pass_arg args[SW__POOL_MAX_THREADS];
  pthread_t tids[SW__POOL_MAX_THREADS];
  int started = 0;
  for (int t = 1; t < nthreads; t++) {
    args[t] = (sw__pass_arg){ ps, t };
    if (pthread_create(&tids[t], NULL, sw__pass_run, &args[t]) != 0)
      break;   /* the threads that did start take its rows */
    started = t;
  }
  args[0] = (sw__pass_arg){ ps, 0 };
  sw__pass_run(&args[0]);
  for (int t = 1; t <= started; t++)
    pthread_join(tids[t], NULL);
}

int
sw_pool_composite(sw_pool *p, const sw_composite_job *job, int v0, int v1,
                  float *inter, float *alpha, sw_composite_stats *st,
                  sw_diag *diag)
{
  memset(st, 0, sizeof *st);
  if (v1 <= v0)
    return 0;
  size_t need = ((size_t)job->f->width + 1) * SW_COMPOSITE_BLOCK;
  if (need > p->cap) {
    float *a = realloc(p->alpha, need * (size_t)p->threads * sizeof *a);
    if (a == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory for scratch");
    p->alpha = a;
    uint32_t *n = realloc(p->next, need * (size_t)p->threads * sizeof *n);
    if (n == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory for scratch");
    p->next = n;
    p->cap = need;
  }
  sw__pass *ps = calloc(1, sizeof *ps);
  if (ps == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory");
  ps->pool = p;
  ps->job = job;
  ps->inter = inter;
  ps->alpha = alpha;
  ps->v1 = v1;
  ps->block = SW_COMPOSITE_BLOCK;
  int blocks = (v1 - v0 + SW_COMPOSITE_BLOCK - 1) / SW_COMPOSITE_BLOCK;
  sw__pass_go(ps, v0, p->threads < blocks ? p->threads : blocks);
  for (int t = 0; t < p->threads; t++) {
    st->run_pixels += ps->st[t].run_pixels;
    st->samples += ps->st[t].samples;
    st->composited += ps->st[t].composited;
    st->opaque_rays += ps->st[t].opaque_rays;
  }
  free(ps);
  return 0;
}

void
sw_pool_warp(sw_pool *p, const sw_factor *f, const float *inter, int channels,
             sw_image *out)
{
  sw__pass ps;
  memset(&ps, 0, sizeof ps);
  ps.pool = p;
  ps.f = f;
  ps.inter_in = inter;
  ps.channels = channels;
  ps.out = out;
  ps.v1 = out->height;
  ps.block = SW__WARP_ROWS;
  int blocks = (out->height + SW__WARP_ROWS - 1) / SW__WARP_ROWS;
  sw__pass_go(&ps, 0, p->threads < blocks ? p->threads : blocks);
}
