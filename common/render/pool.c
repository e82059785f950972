/* pool.c: compositing and warping over the threads of one process, kept
 * from pass to pass. */
#include "sw_pool.h"
#include "sw_mip.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define SW__POOL_MAX_THREADS 64
#define SW__WARP_ROWS 16

typedef struct sw__pass sw__pass;

/* The threads are started once, on the first pass that needs them, and
 * kept: a pass wakes them (gen), runs its share in the calling thread too,
 * and waits until all have finished theirs (busy).  Starting threads for
 * every pass cost two thread creations a frame. */
struct sw_pool {
  int threads;
  float *alpha;       /* threads * cap */
  uint32_t *next;     /* threads * cap */
  size_t cap;         /* per thread, in entries */
  pthread_mutex_t mu;
  pthread_cond_t wake, done;
  int started;        /* worker threads running (ids 1 .. started) */
  unsigned gen;       /* passes dispatched */
  int busy;           /* workers still in the current pass */
  int quit;
  pid_t pid;          /* the process the workers run in */
  sw__pass *pass;     /* the current pass */
  int pass_threads;   /* threads the current pass uses */
  pthread_t tid[SW__POOL_MAX_THREADS];
  double cpu_max[2], cpu_sum[2];   /* last composite [0] and warp [1] pass */
};

/* One parallel pass: each thread takes blocks of rows from a shared counter. */
struct sw__pass {
  sw_pool *pool;
  const sw_composite_job *job;   /* NULL for a warp */
  const sw_factor *f;
  const float *inter_in;
  float *inter, *alpha;
  int channels;
  sw_image *out;
  int v1, block;
  atomic_int next_row;
  /* Per thread, a cache line each: the counts and the CPU time it spent. */
  struct {
    sw_composite_stats st;
    double cpu_ms;
    char pad[64 - (sizeof(sw_composite_stats) + sizeof(double)) % 64];
  } t[SW__POOL_MAX_THREADS];
};

static double
sw__thread_cpu_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void
sw__pass_run(sw__pass *ps, int id)
{
  double c0 = sw__thread_cpu_ms();
  sw_composite_scratch scr = {
    ps->pool->alpha ? ps->pool->alpha + (size_t)id * ps->pool->cap : NULL,
    ps->pool->next ? ps->pool->next + (size_t)id * ps->pool->cap : NULL,
  };
  for (;;) {
    int v0 = atomic_fetch_add(&ps->next_row, ps->block);
    if (v0 >= ps->v1)
      break;
    int v1 = v0 + ps->block < ps->v1 ? v0 + ps->block : ps->v1;
    if (ps->job != NULL && ps->job->mode != SW_MODE_COMPOSITE)
      sw_mip_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->t[id].st);
    else if (ps->job != NULL)
      sw_composite_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->t[id].st);
    else
      sw_warp_rows(ps->f, ps->inter_in, ps->channels, ps->out, v0, v1);
  }
  ps->t[id].cpu_ms = sw__thread_cpu_ms() - c0;
}

typedef struct {
  sw_pool *pool;
  int id;
  unsigned gen;   /* passes dispatched before it started: it waits for the next */
} sw__worker_arg;

static void *
sw__worker(void *arg)
{
  sw_pool *p = ((sw__worker_arg *)arg)->pool;
  int id = ((sw__worker_arg *)arg)->id;
  unsigned seen = ((sw__worker_arg *)arg)->gen;
  free(arg);
  pthread_mutex_lock(&p->mu);
  for (;;) {
    while (!p->quit && p->gen == seen)
      pthread_cond_wait(&p->wake, &p->mu);
    if (p->quit)
      break;
    seen = p->gen;
    sw__pass *ps = p->pass;
    int in = id < p->pass_threads;
    pthread_mutex_unlock(&p->mu);
    if (in)
      sw__pass_run(ps, id);
    pthread_mutex_lock(&p->mu);
    if (--p->busy == 0)
      pthread_cond_signal(&p->done);
  }
  pthread_mutex_unlock(&p->mu);
  return NULL;
}

/* Starts the workers a pass of n threads needs (those that cannot start
 * leave their rows to the others). */
static void
sw__pool_start(sw_pool *p, int n)
{
  while (p->started + 1 < n) {
    sw__worker_arg *a = malloc(sizeof *a);
    if (a == NULL)
      return;
    pthread_mutex_lock(&p->mu);
    *a = (sw__worker_arg){ p, p->started + 1, p->gen };
    int err = pthread_create(&p->tid[p->started + 1], NULL, sw__worker, a);
    if (err == 0)
      p->started++;
    pthread_mutex_unlock(&p->mu);
    if (err != 0) {
      free(a);
      return;
    }
  }
}

/* A forked child has none of its parent's workers (and the lock may have
 * been held by one of them when it forked): it starts its own. */
static void
sw__pool_forked(sw_pool *p)
{
  pid_t pid = getpid();
  if (p->pid == pid)
    return;
  p->pid = pid;
  if (p->started > 0) {
    p->started = 0;
    p->busy = 0;
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->wake, NULL);
    pthread_cond_init(&p->done, NULL);
  }
}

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
  if (pthread_mutex_init(&p->mu, NULL) != 0) {
    free(p);
    return sw_diag_set(diag, SW_ENOMEM, "pool: no mutex");
  }
  if (pthread_cond_init(&p->wake, NULL) != 0) {
    pthread_mutex_destroy(&p->mu);
    free(p);
    return sw_diag_set(diag, SW_ENOMEM, "pool: no condition variable");
  }
  if (pthread_cond_init(&p->done, NULL) != 0) {
    pthread_cond_destroy(&p->wake);
    pthread_mutex_destroy(&p->mu);
    free(p);
    return sw_diag_set(diag, SW_ENOMEM, "pool: no condition variable");
  }
  p->threads = threads;
  p->pid = getpid();
  *out = p;
  return 0;
}

void
sw_pool_free(sw_pool *p)
{
  if (p == NULL)
    return;
  sw__pool_forked(p);
  pthread_mutex_lock(&p->mu);
  p->quit = 1;
  pthread_cond_broadcast(&p->wake);
  pthread_mutex_unlock(&p->mu);
  for (int t = 1; t <= p->started; t++)
    pthread_join(p->tid[t], NULL);
  pthread_cond_destroy(&p->done);
  pthread_cond_destroy(&p->wake);
  pthread_mutex_destroy(&p->mu);
  free(p->alpha);
  free(p->next);
  free(p);
}

int
sw_pool_threads(const sw_pool *p)
{
  return p->threads;
}

void
sw_pool_cpu(const sw_pool *p, int warp, double *max_ms, double *sum_ms)
{
  *max_ms = p->cpu_max[warp != 0];
  *sum_ms = p->cpu_sum[warp != 0];
}

static void
sw__pass_go(sw__pass *ps, int v0, int nthreads, int kind)
{
  sw_pool *p = ps->pool;
  atomic_init(&ps->next_row, v0);
  sw__pool_forked(p);
  if (nthreads > 1)
    sw__pool_start(p, nthreads);
  int workers = p->started;
  if (workers > 0) {
    pthread_mutex_lock(&p->mu);
    p->pass = ps;
    p->pass_threads = nthreads;
    p->busy = workers;
    p->gen++;
    pthread_cond_broadcast(&p->wake);
    pthread_mutex_unlock(&p->mu);
  }
  sw__pass_run(ps, 0);
  if (workers > 0) {
    pthread_mutex_lock(&p->mu);
    while (p->busy > 0)
      pthread_cond_wait(&p->done, &p->mu);
    p->pass = NULL;
    pthread_mutex_unlock(&p->mu);
  }
  double mx = 0, sum = 0;
  for (int t = 0; t < nthreads && t <= workers; t++) {
    sum += ps->t[t].cpu_ms;
    mx = ps->t[t].cpu_ms > mx ? ps->t[t].cpu_ms : mx;
  }
  p->cpu_max[kind] = mx;
  p->cpu_sum[kind] = sum;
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
  sw__pass_go(ps, v0, p->threads < blocks ? p->threads : blocks, 0);
  for (int t = 0; t < p->threads; t++) {
    st->run_pixels += ps->t[t].st.run_pixels;
    st->samples += ps->t[t].st.samples;
    st->composited += ps->t[t].st.composited;
    st->opaque_rays += ps->t[t].st.opaque_rays;
  }
  free(ps);
  return 0;
}

void
sw_pool_warp(sw_pool *p, const sw_factor *f, const float *inter, int channels,
             sw_image *out)
{
  sw__pass *ps = calloc(1, sizeof *ps);
  if (ps == NULL) {
    /* Without memory for the pass, this thread warps alone. */
    sw_warp_rows(f, inter, channels, out, 0, out->height);
    return;
  }
  ps->pool = p;
  ps->f = f;
  ps->inter_in = inter;
  ps->channels = channels;
  ps->out = out;
  ps->v1 = out->height;
  ps->block = SW__WARP_ROWS;
  int blocks = (out->height + SW__WARP_ROWS - 1) / SW__WARP_ROWS;
  sw__pass_go(ps, 0, p->threads < blocks ? p->threads : blocks, 1);
  free(ps);
}
