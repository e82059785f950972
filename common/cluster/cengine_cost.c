/* cengine_cost.c: what a strip of an axis costs, measured on the
 * coordinator's own renderer (sw_cost.h).
 *
 * From an axis's second frame (its first one is the coordinator's busiest:
 * every row compressed and sent), a thread of its own, at a low priority
 * (nice 10), composites blocks of that frame's scanlines, times each on
 * the thread's CPU clock (the machine's other load does not count, nor do
 * this process's other threads), and fits the time per sample, per row
 * walked, per run and per scanline by least squares; the axis is planned
 * on samples until the fit lands, at the start of a later frame.  The
 * loop's thread only starts it and takes its result: a frame never waits
 * for it (on the loop's thread it took 40-60 ms of one frame).  Each block
 * is timed in SW__COST_PASSES passes over all of them, the least kept:
 * passes spread in time, so a burst of load (a sibling hyperthread, a
 * cache another task emptied) inflates a block in one pass, not in all.
 * Measured here, not on the workers: their strips are few and always the
 * same ones (the sparse one goes to the slow worker every frame), so the
 * terms and the speeds could not be told apart; the coordinator runs the
 * workers' code on the same scene, and only the ratios between the terms
 * are kept, which a slower CPU or a quota leaves as they are.
 */
#include "cengine_int.h"

#include "sw_frame.h"
#include "sw_orient.h"
#include "sw_now.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

/* The blocks timed at most (spread over the frame), and the passes over
 * them (the least of each block's kept: the first pass also faults the
 * rows in). */
#define SW__COST_BLOCKS 64
#define SW__COST_PASSES 5
#define SW__COST_NICE 10

/* One fit in its thread.  The loop's thread fills the inputs, starts it,
 * and reads the outputs only after joining it (done says it may). */
struct sw__cost_job {
  pthread_t tid;
  int axis;
  const sw_encoding *enc;     /* the renderer's: built once, lives as long */
  sw_frame_scene sc;
  sw_view view;
  atomic_int stop, done;
  /* Outputs. */
  sw_cost_model model;
  double units;               /* the frame's cost by model over its samples */
  int ok;
};

static double
sw__thread_ms(void)
{
  struct timespec t;
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t) != 0)
    return 0.0;
  return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

/* The renderer's scene, as its own frames see it (renderer.c). */
static void
sw__scene_of(sw_frame_scene *sc, const sw_renderer *r)
{
  const sw_volume *vol = sw_renderer_volume(r);
  const sw_render_opts *o = sw_renderer_opts(r);
  *sc = (sw_frame_scene){
    .dims = { vol->dims[0], vol->dims[1], vol->dims[2] },
    .spacing = { vol->spacing[0], vol->spacing[1], vol->spacing[2] },
    .cls = sw_renderer_classifier(r), .depth = sw_renderer_depth(r), .substeps = o->substeps,
    .shade = o->shade, .supersample = o->supersample, .stop_alpha = o->stop_alpha,
    .mode = o->mode,
  };
  sc->rotated = sw_orient_rotated(vol);
  sw_orient_rotation(vol, sc->rot);
  sc->cropped = vol->cropped;
  memcpy(sc->crop_centre, vol->crop_centre, sizeof sc->crop_centre);
  sc->crop_diag = vol->crop_diag;
  sc->nclip = vol->nclip;
  memcpy(sc->clip, vol->clip, sizeof sc->clip);
}

/* The fit of job's frame: job->ok and its model when it found one.  Reads
 * the renderer's encoding, classifier and volume, which nothing changes
 * while the engine lives; writes only its own frame and buffers. */
static void
sw__cost_measure(struct sw__cost_job *job)
{
  sw_frame fr;
  sw_frame_init(&fr);
  double *terms = NULL, *x = NULL, *ms = NULL;
  sw_composite_scratch scr = { NULL, NULL };
  sw_diag d = { "" };
  const sw_encoding *e = job->enc;
  if (sw_frame_begin(&fr, &job->sc, &job->view, &d) != 0 || fr.f.axis != job->axis ||
      sw_frame_prepare(&fr, &job->sc, e, &d) != 0)
    goto done;
  const int H = fr.f.height, W = fr.f.width;
  const int nblocks = (H + SW_COMPOSITE_BLOCK - 1) / SW_COMPOSITE_BLOCK;
  const int step = nblocks > SW__COST_BLOCKS ? (nblocks + SW__COST_BLOCKS - 1) / SW__COST_BLOCKS : 1;
  const size_t nb = (size_t)(nblocks > 0 ? nblocks : 1);
  terms = malloc((size_t)SW_COST_TERMS * (size_t)(H > 0 ? H : 1) * sizeof *terms);
  x = malloc((size_t)SW_COST_TERMS * nb * sizeof *x);
  ms = malloc(nb * sizeof *ms);
  scr.alpha = malloc((size_t)SW_COMPOSITE_BLOCK * (size_t)W * sizeof *scr.alpha + 1);
  scr.next = malloc((size_t)SW_COMPOSITE_BLOCK * ((size_t)W + 1) * sizeof *scr.next + 8);
  if (!terms || !x || !ms || !scr.alpha || !scr.next)
    goto done;   /* out of memory: samples, as before any fit */
  sw_partition_cost_terms(e, &fr.f, fr.place, job->sc.substeps, terms);
  size_t n = 0;
  for (int b = 0; b < nblocks; b += step) {
    const int v0 = b * SW_COMPOSITE_BLOCK;
    const int v1 = v0 + SW_COMPOSITE_BLOCK < H ? v0 + SW_COMPOSITE_BLOCK : H;
    for (int t = 0; t < SW_COST_TERMS; t++) {
      double s = 0.0;
      for (int v = v0; v < v1; v++)
        s += terms[(size_t)t * (size_t)H + (size_t)v];
      x[n * SW_COST_TERMS + (size_t)t] = s;
    }
    n++;
  }
  for (int k = 0; k < SW__COST_PASSES; k++) {
    size_t i = 0;
    for (int b = 0; b < nblocks; b += step, i++) {
      if (atomic_load(&job->stop))
        goto done;
      const int v0 = b * SW_COMPOSITE_BLOCK;
      const int v1 = v0 + SW_COMPOSITE_BLOCK < H ? v0 + SW_COMPOSITE_BLOCK : H;
      sw_composite_stats st;
      memset(&st, 0, sizeof st);
      const double t0 = sw__thread_ms();
      sw_composite_rows(&fr.job, v0, v1, fr.inter, NULL, &scr, &st);
      const double t = sw__thread_ms() - t0;
      ms[i] = k == 0 || t < ms[i] ? t : ms[i];
      if (k == 0)
        sw__cengine_trace("coststat axis=%d b=%zu run_pixels=%llu samples=%llu composited=%llu opaque=%llu\n",
                          job->axis, i, (unsigned long long)st.run_pixels,
                          (unsigned long long)st.samples, (unsigned long long)st.composited,
                          (unsigned long long)st.opaque_rays);
    }
  }
  /* A fit that fails (no samples in view, a clock that did not move)
   * leaves the samples alone: what the planner did before. */
  for (size_t i = 0; i < n; i++)
    sw__cengine_trace("costblock axis=%d az=%.3f el=%.3f b=%zu x=%.0f,%.0f,%.0f,%.0f ms=%.6f\n",
                      job->axis, job->view.azimuth, job->view.elevation, i,
                      x[i * SW_COST_TERMS], x[i * SW_COST_TERMS + 1], x[i * SW_COST_TERMS + 2],
                      x[i * SW_COST_TERMS + 3], ms[i]);
  if (sw_cost_fit(&job->model, x, ms, n, NULL, &d) != 0)
    goto done;
  double cost = 0.0, samples = 0.0;
  for (size_t i = 0; i < n; i++) {
    cost += sw_cost_model_eval(&job->model, x + i * SW_COST_TERMS);
    samples += x[i * SW_COST_TERMS + SW_COST_SAMPLES];
  }
  if (samples > 0 && cost >= samples) {
    job->units = cost / samples;
    job->ok = 1;
  }
done:
  free(terms);
  free(x);
  free(ms);
  free(scr.alpha);
  free(scr.next);
  sw_frame_destroy(&fr);
}

static void *
sw__cost_run(void *arg)
{
  struct sw__cost_job *job = arg;
  /* Below the loop's thread and the workers: on Linux a thread's own
   * niceness (its id as the process).  Failing leaves it at the default. */
  (void)setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), SW__COST_NICE);
  sw__cost_measure(job);
  atomic_store(&job->done, 1);
  return NULL;
}

/* The axis's cost becomes model, worth units samples' units on the fit's
 * frame: the kind factor, a cost per ms, moves with it, so that the
 * workers' general speeds stay what they were. */
static void
sw__cost_set(sw_cengine *ce, int axis, const sw_cost_model *model, double units)
{
  const double r = units / ce->cost_units[axis];
  for (int i = 0; i < ce->nkind[axis]; i++)
    ce->kind[axis][i] *= r;
  ce->cost[axis] = *model;
  ce->cost_units[axis] = units;
}

/* The running fit joined; its result taken when it is still for the
 * encoding its axis has. */
static void
sw__cost_join(sw_cengine *ce)
{
  struct sw__cost_job *job = ce->cost_job;
  pthread_join(job->tid, NULL);
  if (job->ok && !atomic_load(&job->stop) && ce->pax[job->axis].enc == job->enc) {
    sw__cost_set(ce, job->axis, &job->model, job->units);
    sw__cengine_trace("cost t=%.3f axis=%d q=%.4f,%.4f,%.4f,%.4f units=%.4f\n", sw_now_ms(),
                      job->axis, (double)job->model.q[SW_COST_SAMPLES] / SW_COST_ONE,
                      (double)job->model.q[SW_COST_ROWS] / SW_COST_ONE,
                      (double)job->model.q[SW_COST_RUNS] / SW_COST_ONE,
                      (double)job->model.q[SW_COST_LINES] / SW_COST_ONE, job->units);
  }
  free(job);
  ce->cost_job = NULL;
}

void
sw__cengine_cost_reset(sw_cengine *ce, int axis)
{
  sw_cost_model m;
  sw_cost_model_samples(&m);
  sw__cost_set(ce, axis, &m, 1.0);
  ce->tau[axis].n = 0;   /* another encoding's scanlines */
  ce->cost_due[axis] = ce->method == SW_PARTITION_WEIGHTED && !ce->o.cost_samples;
}

void
sw__cengine_cost_frame(sw_cengine *ce, const sw_view *view, int axis, const sw_encoding *enc,
                       int first)
{
  if (ce->cost_job != NULL && atomic_load(&ce->cost_job->done))
    sw__cost_join(ce);
  if (first || ce->cost_job != NULL || !ce->cost_due[axis])
    return;
  ce->cost_due[axis] = 0;
  struct sw__cost_job *job = calloc(1, sizeof *job);
  if (job == NULL)
    return;   /* samples: the planner's cost before any fit */
  job->axis = axis;
  job->enc = enc;
  job->view = *view;
  sw__scene_of(&job->sc, ce->r);
  atomic_init(&job->stop, 0);
  atomic_init(&job->done, 0);
  if (pthread_create(&job->tid, NULL, sw__cost_run, job) != 0) {
    free(job);
    return;
  }
  ce->cost_job = job;
}

void
sw__cengine_cost_stop(sw_cengine *ce)
{
  if (ce->cost_job == NULL)
    return;
  atomic_store(&ce->cost_job->stop, 1);
  sw__cost_join(ce);
}

int
sw_cengine_cost_settle(sw_cengine *ce)
{
  if (ce->cost_job == NULL)
    return 0;
  sw__cost_join(ce);
  return 1;
}

double
sw__cengine_cost_now(const sw_cengine *ce, double cost)
{
  const sw__cframe *F = ce->fr;
  if (F == NULL || !(F->cost_units > 0))
    return cost;
  return cost * (ce->cost_units[F->f.axis] / F->cost_units);
}

const sw_cost_model *
sw_cengine_cost_model(const sw_cengine *ce, int axis)
{
  return axis >= 0 && axis < 3 ? &ce->cost[axis] : NULL;
}
