/* pool.c: compositing and warping over the threads of one process, kept
 * from pass to pass.
 *
 * With two threads both are busy through each stage of a frame, and what
 * is lost is in their meetings: a thread that sleeps until the other is
 * done, and its wake-up (README, "Issue 13: two threads").  So a frame is
 * one pass (sw_pool_render): a thread that finds no scanline block left
 * goes on to the final rows whose intermediate rows are all composited,
 * and a thread that waits for the others spins a little before it sleeps.
 *
 * What was left was each thread working slower than alone: 5-7% in the
 * compositing and 8-21% in the warp, block by block.  Neighbouring
 * scanline blocks read the same rows of the encoding, and neighbouring
 * final rows the same intermediate rows, so a thread that takes every
 * other block reads again what the other one has in its caches.  So the
 * threads take runs of neighbouring blocks, long at first and shorter as
 * the blocks run out (sw__take), which keeps the end of each stage as
 * finely divided as before.
 */
#include "sw_pool.h"
#include "sw_mip.h"
#include "sw_now.h"
#include "sw_warp.h"

#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define SW__POOL_MAX_THREADS 64
/* Final rows a warp block holds: few, so that the last blocks of two
 * threads end close together (a 1024-pixel row is a few microseconds). */
#define SW__WARP_ROWS 8
/* How long a thread spins for the others before it sleeps.  A wake-up
 * costs tens of microseconds on a loaded machine and more on an idle
 * virtual one, while the waits inside a frame are mostly shorter; past
 * this, spinning would only take a core from someone else. */
#define SW__SPIN_MS 0.25

typedef struct sw__pass sw__pass;

/* A warp block: final rows [8 b, 8 b + 8) read composite blocks
 * [klo, khi] (none when khi < klo). */
typedef struct {
  int b, klo, khi;
} sw__wblock;

/* The threads are started once, on the first pass that needs them, and
 * kept: a pass wakes them (gen), runs its share in the calling thread too,
 * and waits until all have finished theirs (busy).  Starting threads for
 * every pass cost two thread creations a frame. */
struct sw_pool {
  int threads;
  float *alpha;       /* threads * cap */
  uint32_t *next;     /* threads * cap */
  size_t cap;         /* per thread, in entries */
  atomic_int *done;   /* per composite block of a render pass: composited */
  size_t done_cap;
  sw__wblock *wb;     /* a render pass's warp blocks, in the order taken */
  size_t wb_cap;
  pthread_mutex_t mu;
  pthread_cond_t wake, done_cv;
  int started;        /* worker threads running (ids 1 .. started) */
  atomic_uint gen;    /* passes dispatched */
  unsigned alert;     /* sw_pool_wake calls: a pass comes soon */
  atomic_int busy;    /* workers still in the current pass */
  int sleeping;       /* the caller sleeps on done_cv for busy to reach 0 */
  int quit;
  pid_t pid;          /* the process the workers run in */
  sw__pass *pass;     /* the current pass */
  int pass_threads;   /* threads the current pass uses */
  pthread_t tid[SW__POOL_MAX_THREADS];
  double cpu_max[2], cpu_sum[2];   /* last composite [0] and warp [1] work */
  sw_pool_timing timing;           /* of the last pass */
};

/* One parallel pass: scanline blocks from one counter, then warp blocks
 * from another (either may be empty). */
struct sw__pass {
  sw_pool *pool;
  const sw_composite_job *job;   /* NULL: no compositing */
  float *inter, *alpha;
  int v0, v1;                    /* scanlines to composite */
  atomic_int next_comp;          /* scanline blocks handed out */
  const sw_factor *f;            /* NULL: no warp */
  const float *inter_in;
  int channels;
  sw_image *out;
  int nwb;                       /* warp blocks */
  const sw__wblock *wb;          /* NULL: block i is rows [8 i, 8 i + 8), no waiting */
  atomic_int next_warp;          /* warp blocks handed out */
  atomic_int *done;              /* per scanline block, when warp blocks wait on them */
  int threads;                   /* that share the blocks */
  double t0;                     /* dispatch, sw_now_ms */
  /* Per thread, a cache line each: counts, CPU times and wall times. */
  struct {
    sw_composite_stats st;
    double cpu_comp, cpu_warp;   /* CPU ms in each stage */
    double start, comp_end, end, wait;   /* wall ms: started, left the compositing,
                                            done; waiting for scanlines meanwhile */
    int ran;
    char pad[64 - (sizeof(sw_composite_stats) + 6 * sizeof(double) + sizeof(int)) % 64];
  } t[SW__POOL_MAX_THREADS];
};

static double
sw__thread_cpu_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* A spinning thread's pause: it leaves the core's resources to others. */
static inline void
sw__relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

/* Waits until composite blocks [klo, khi] are all done; *seen, this
 * thread's knowledge, is the first block not yet seen done (flags only go
 * from 0 to 1 within a pass).  Every block has been handed out when a
 * thread warps, so the wait ends: it is the others' last runs.  Past the
 * spin budget it yields, so that a preempted compositor gets the core. */
static void
sw__wait_blocks(atomic_int *done, int klo, int khi, int *seen)
{
  for (int k = klo > *seen ? klo : *seen; k <= khi; k++) {
    double t0 = -1.0;
    while (!atomic_load_explicit(&done[k], memory_order_acquire)) {
      double t = sw_now_ms();
      if (t0 < 0)
        t0 = t;
      if (t - t0 < SW__SPIN_MS)
        sw__relax();
      else
        sched_yield();
    }
    if (k == *seen)
      (*seen)++;
  }
  /* Blocks below klo may still be pending: *seen moves past k only while
   * the blocks before it are known done. */
}

/* The next run [*a, *b) of items [0, n) that threads share through next
 * (*a == *b == n when none are left).  Guided: a run is a 2 * threads-th
 * of what is left, at least one, so runs are long while there are many
 * (neighbouring blocks read the same rows: README, "Issue 13: two
 * threads") and single blocks at the end, where threads of unequal speed
 * must end together. */
static void
sw__take(atomic_int *next, int n, int threads, int *a, int *b)
{
  int i = atomic_load_explicit(next, memory_order_relaxed);
  for (;;) {
    if (i >= n) {
      *a = *b = n;
      return;
    }
    int run = (n - i) / (2 * threads);
    run = run < 1 ? 1 : run;
    if (atomic_compare_exchange_weak_explicit(next, &i, i + run, memory_order_relaxed,
                                              memory_order_relaxed)) {
      *a = i;
      *b = i + run;
      return;
    }
  }
}

static void
sw__pass_run(sw__pass *ps, int id)
{
  sw_pool *p = ps->pool;
  double c0 = sw__thread_cpu_ms(), c1 = c0;
  ps->t[id].start = sw_now_ms();
  ps->t[id].ran = 1;
  if (ps->job != NULL) {
    sw_composite_scratch scr = {
      p->alpha ? p->alpha + (size_t)id * p->cap : NULL,
      p->next ? p->next + (size_t)id * p->cap : NULL,
    };
    const int B = SW_COMPOSITE_BLOCK;
    const int nb = (ps->v1 - ps->v0 + B - 1) / B;
    int k = 0, kend = 0;
    for (;; k++) {
      if (k >= kend)
        sw__take(&ps->next_comp, nb, ps->threads, &k, &kend);
      if (k >= nb)
        break;
      int v0 = ps->v0 + k * B;
      int v1 = v0 + B < ps->v1 ? v0 + B : ps->v1;
      if (ps->job->mode != SW_MODE_COMPOSITE)
        sw_mip_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->t[id].st);
      else
        sw_composite_rows(ps->job, v0, v1, ps->inter, ps->alpha, &scr, &ps->t[id].st);
      if (ps->done != NULL)
        atomic_store_explicit(&ps->done[k], 1, memory_order_release);
    }
    c1 = sw__thread_cpu_ms();
  }
  ps->t[id].comp_end = sw_now_ms();
  if (ps->f != NULL) {
    int seen = 0;
    double wait = 0;
    int i = 0, iend = 0;
    for (;; i++) {
      if (i >= iend)
        sw__take(&ps->next_warp, ps->nwb, ps->threads, &i, &iend);
      if (i >= ps->nwb)
        break;
      int b = i;
      if (ps->wb != NULL) {
        b = ps->wb[i].b;
        if (ps->wb[i].khi >= ps->wb[i].klo) {
          double w0 = sw_now_ms();
          sw__wait_blocks(ps->done, ps->wb[i].klo, ps->wb[i].khi, &seen);
          wait += sw_now_ms() - w0;
        }
      }
      int y0 = b * SW__WARP_ROWS;
      int y1 = y0 + SW__WARP_ROWS < ps->out->height ? y0 + SW__WARP_ROWS : ps->out->height;
      sw_warp_rows(ps->f, ps->inter_in, ps->channels, ps->out, y0, y1);
    }
    ps->t[id].wait = wait;
  }
  double c2 = sw__thread_cpu_ms();
  ps->t[id].cpu_comp = c1 - c0;
  ps->t[id].cpu_warp = c2 - c1;
  ps->t[id].end = sw_now_ms();
}

typedef struct {
  sw_pool *pool;
  int id;
  unsigned gen;   /* passes dispatched before it started: it waits for the next */
} sw__worker_arg;

/* The worker's side of the end of a pass: the last one out wakes the
 * caller if it sleeps (else the caller sees busy reach 0 as it spins). */
static void
sw__worker_leave(sw_pool *p)
{
  pthread_mutex_lock(&p->mu);
  if (atomic_fetch_sub(&p->busy, 1) == 1 && p->sleeping)
    pthread_cond_signal(&p->done_cv);
  pthread_mutex_unlock(&p->mu);
}

static void *
sw__worker(void *arg)
{
  sw_pool *p = ((sw__worker_arg *)arg)->pool;
  int id = ((sw__worker_arg *)arg)->id;
  unsigned seen = ((sw__worker_arg *)arg)->gen, alerted = 0;
  free(arg);
  for (;;) {
    /* A pass that follows soon (the next stage, the next frame of an
     * orbit) finds it awake. */
    double t0 = sw_now_ms();
    while (atomic_load(&p->gen) == seen && sw_now_ms() - t0 < SW__SPIN_MS)
      sw__relax();
    pthread_mutex_lock(&p->mu);
    while (!p->quit && atomic_load(&p->gen) == seen && p->alert == alerted)
      pthread_cond_wait(&p->wake, &p->mu);
    if (p->quit)
      break;
    if (atomic_load(&p->gen) == seen) {   /* sw_pool_wake: spin for the pass */
      alerted = p->alert;
      pthread_mutex_unlock(&p->mu);
      continue;
    }
    alerted = p->alert;
    seen = atomic_load(&p->gen);
    sw__pass *ps = p->pass;
    int in = id < p->pass_threads;
    pthread_mutex_unlock(&p->mu);
    if (in)
      sw__pass_run(ps, id);
    sw__worker_leave(p);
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
    *a = (sw__worker_arg){ p, p->started + 1, atomic_load(&p->gen) };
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
    atomic_store(&p->busy, 0);
    p->sleeping = 0;
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->wake, NULL);
    pthread_cond_init(&p->done_cv, NULL);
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
  if (pthread_cond_init(&p->done_cv, NULL) != 0) {
    pthread_cond_destroy(&p->wake);
    pthread_mutex_destroy(&p->mu);
    free(p);
    return sw_diag_set(diag, SW_ENOMEM, "pool: no condition variable");
  }
  atomic_init(&p->gen, 0);
  atomic_init(&p->busy, 0);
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
  pthread_cond_destroy(&p->done_cv);
  pthread_cond_destroy(&p->wake);
  pthread_mutex_destroy(&p->mu);
  free(p->alpha);
  free(p->next);
  free(p->done);
  free(p->wb);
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

void
sw_pool_wake(sw_pool *p)
{
  sw__pool_forked(p);
  if (p->started == 0)
    return;
  pthread_mutex_lock(&p->mu);
  p->alert++;
  pthread_cond_broadcast(&p->wake);
  pthread_mutex_unlock(&p->mu);
}

const sw_pool_timing *
sw_pool_last_timing(const sw_pool *p)
{
  return &p->timing;
}

/* The caller's side of the end of a pass: spin, then sleep, until every
 * worker has left it. */
static void
sw__pass_join(sw_pool *p)
{
  double t0 = sw_now_ms();
  while (atomic_load(&p->busy) > 0 && sw_now_ms() - t0 < SW__SPIN_MS)
    sw__relax();
  if (atomic_load(&p->busy) == 0)
    return;
  pthread_mutex_lock(&p->mu);
  p->sleeping = 1;
  while (atomic_load(&p->busy) > 0)
    pthread_cond_wait(&p->done_cv, &p->mu);
  p->sleeping = 0;
  pthread_mutex_unlock(&p->mu);
}

/* Runs ps over nthreads threads, the caller's included, and records its
 * CPU and wall times. */
static void
sw__pass_go(sw__pass *ps, int nthreads)
{
  sw_pool *p = ps->pool;
  sw__pool_forked(p);
  if (nthreads > 1)
    sw__pool_start(p, nthreads);
  int workers = p->started;
  ps->threads = nthreads < workers + 1 ? nthreads : workers + 1;
  ps->t0 = sw_now_ms();
  if (workers > 0) {
    pthread_mutex_lock(&p->mu);
    p->pass = ps;
    p->pass_threads = nthreads;
    atomic_store(&p->busy, workers);
    atomic_fetch_add(&p->gen, 1);
    pthread_cond_broadcast(&p->wake);
    pthread_mutex_unlock(&p->mu);
  }
  sw__pass_run(ps, 0);
  if (workers > 0) {
    sw__pass_join(p);
    p->pass = NULL;
  }
  double t1 = sw_now_ms();
  int n = ps->threads;
  double mx[2] = { 0, 0 }, sum[2] = { 0, 0 };
  sw_pool_timing tm = { .threads = n, .wall_ms = t1 - ps->t0 };
  for (int t = 0; t < n; t++) {
    double c[2] = { ps->t[t].cpu_comp, ps->t[t].cpu_warp };
    for (int k = 0; k < 2; k++) {
      sum[k] += c[k];
      mx[k] = c[k] > mx[k] ? c[k] : mx[k];
    }
    if (!ps->t[t].ran) {
      tm.idle_ms += tm.wall_ms;
      continue;
    }
    double ce = ps->t[t].comp_end - ps->t0;
    tm.composite_ms = ce > tm.composite_ms ? ce : tm.composite_ms;
    double late = ps->t[t].start - ps->t0;
    tm.late_ms = late > tm.late_ms ? late : tm.late_ms;
    tm.wait_ms += ps->t[t].wait;
    tm.idle_ms += late + ps->t[t].wait + (t1 - ps->t[t].end);
  }
  for (int k = 0; k < 2; k++) {
    p->cpu_max[k] = mx[k];
    p->cpu_sum[k] = sum[k];
  }
  p->timing = tm;
}

/* Room for each thread's compositing scratch at job's width. */
static int
sw__pool_scratch(sw_pool *p, const sw_composite_job *job, sw_diag *diag)
{
  size_t need = ((size_t)job->f->width + 1) * SW_COMPOSITE_BLOCK;
  if (need <= p->cap)
    return 0;
  size_t all;
  if (sw_size_mul(&all, need, (size_t)p->threads) != 0)
    return sw_diag_set(diag, SW_ETOOBIG, "pool: scratch for width %d is too large",
                       job->f->width);
  size_t cap = 0;
  if (sw_grow((void **)&p->alpha, &cap, all, sizeof *p->alpha) != 0)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory for scratch");
  cap = 0;
  if (sw_grow((void **)&p->next, &cap, all, sizeof *p->next) != 0)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory for scratch");
  p->cap = need;
  return 0;
}

static void
sw__pass_sum(const sw__pass *ps, int threads, sw_composite_stats *st)
{
  memset(st, 0, sizeof *st);
  for (int t = 0; t < threads; t++) {
    st->run_pixels += ps->t[t].st.run_pixels;
    st->samples += ps->t[t].st.samples;
    st->composited += ps->t[t].st.composited;
    st->opaque_rays += ps->t[t].st.opaque_rays;
  }
}

static int
sw__blocks(int n, int block)
{
  return n > 0 ? (n + block - 1) / block : 0;
}

int
sw_pool_composite(sw_pool *p, const sw_composite_job *job, int v0, int v1,
                  float *inter, float *alpha, sw_composite_stats *st,
                  sw_diag *diag)
{
  memset(st, 0, sizeof *st);
  if (v1 <= v0)
    return 0;
  int err = sw__pool_scratch(p, job, diag);
  if (err)
    return err;
  sw__pass *ps = calloc(1, sizeof *ps);
  if (ps == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory");
  *ps = (sw__pass){ .pool = p, .job = job, .inter = inter, .alpha = alpha, .v0 = v0,
                    .v1 = v1 };
  int blocks = sw__blocks(v1 - v0, SW_COMPOSITE_BLOCK);
  atomic_init(&ps->next_comp, 0);
  atomic_init(&ps->next_warp, 0);
  sw__pass_go(ps, p->threads < blocks ? p->threads : blocks);
  sw__pass_sum(ps, p->threads, st);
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
  *ps = (sw__pass){ .pool = p, .f = f, .inter_in = inter, .channels = channels, .out = out,
                    .nwb = sw__blocks(out->height, SW__WARP_ROWS) };
  atomic_init(&ps->next_comp, 0);
  atomic_init(&ps->next_warp, 0);
  sw__pass_go(ps, p->threads < ps->nwb ? p->threads : ps->nwb);
  free(ps);
}

static int
sw__wblock_cmp(const void *a, const void *b)
{
  const sw__wblock *x = a, *y = b;
  if (x->khi != y->khi)
    return x->khi < y->khi ? -1 : 1;
  return x->b < y->b ? -1 : x->b > y->b;
}

int
sw_pool_render(sw_pool *p, const sw_composite_job *job, float *inter, sw_image *out,
               sw_composite_stats *st, sw_diag *diag)
{
  memset(st, 0, sizeof *st);
  const sw_factor *f = job->f;
  int err = sw__pool_scratch(p, job, diag);
  if (err)
    return err;
  const int nb = sw__blocks(f->height, SW_COMPOSITE_BLOCK);
  const int nwb = sw__blocks(out->height, SW__WARP_ROWS);
  size_t dcap = p->done_cap;
  if (sw_grow((void **)&p->done, &dcap, (size_t)nb + 1, sizeof *p->done) != 0 ||
      sw_grow((void **)&p->wb, &p->wb_cap, (size_t)nwb + 1, sizeof *p->wb) != 0)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory for %d blocks", nb + nwb);
  p->done_cap = dcap;
  for (int k = 0; k < nb; k++)
    atomic_init(&p->done[k], 0);
  /* Warp blocks in the order their rows are composited: a thread done
   * with the compositing first warps what the others' last scanline blocks
   * do not feed. */
  for (int b = 0; b < nwb; b++) {
    int y0 = b * SW__WARP_ROWS, y1 = y0 + SW__WARP_ROWS;
    long lo, hi;
    sw_warp_rows_needed(f, out->width, y0, y1 < out->height ? y1 : out->height, &lo, &hi);
    p->wb[b] = lo > hi ? (sw__wblock){ b, 1, 0 }
                       : (sw__wblock){ b, (int)(lo / SW_COMPOSITE_BLOCK),
                                       (int)(hi / SW_COMPOSITE_BLOCK) };
  }
  qsort(p->wb, (size_t)nwb, sizeof *p->wb, sw__wblock_cmp);
  sw__pass *ps = calloc(1, sizeof *ps);
  if (ps == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "pool: out of memory");
  *ps = (sw__pass){ .pool = p, .job = job, .inter = inter, .v0 = 0, .v1 = f->height,
                    .f = f, .inter_in = inter, .channels = job->channels, .out = out,
                    .nwb = nwb, .wb = p->wb, .done = p->done };
  atomic_init(&ps->next_comp, 0);
  atomic_init(&ps->next_warp, 0);
  int most = nb > nwb ? nb : nwb;
  sw__pass_go(ps, p->threads < most ? p->threads : most);
  sw__pass_sum(ps, p->threads, st);
  free(ps);
  return 0;
}
