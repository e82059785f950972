/* cengine_cost.c: what a strip of an axis costs, measured on the
 * coordinator's own renderer (sw_cost.h).
 *
 * At an axis's second frame (its first one is the coordinator's busiest:
 * every row compressed and sent), the engine composites blocks of that
 * frame's scanlines on this thread, times each on the
 * thread's CPU clock (the machine's other load does not count, nor do
 * this process's other threads), and fits the time per sample, per row
 * walked, per run and per scanline by least squares.  Measured here, not
 * on the workers: their strips are few and always the same ones (the
 * sparse one goes to the slow worker every frame), so the terms and the
 * speeds could not be told apart; the coordinator runs the workers' code
 * on the same scene, and only the ratios between the terms are kept,
 * which a slower CPU or a quota leaves as they are.
 */
#include "cengine_int.h"

#include "sw_frame.h"
#include "sw_orient.h"

#include <stdlib.h>
#include <string.h>
#include <time.h>

/* The blocks timed at most (spread over the frame), each this many times
 * (the least kept: the first pass also faults the rows in). */
#define SW__COST_BLOCKS 64
#define SW__COST_REPS 2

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

int
sw__cengine_cost_fit(sw_cengine *ce, const sw_view *view, sw_cost_model *out, sw_diag *diag)
{
  sw_cost_model_samples(out);
  sw_frame_scene sc;
  sw__scene_of(&sc, ce->r);
  sw_frame fr;
  sw_frame_init(&fr);
  double *terms = NULL, *x = NULL, *ms = NULL;
  sw_composite_scratch scr = { NULL, NULL };
  int err = sw_frame_begin(&fr, &sc, view, diag);
  const sw_encoding *e = NULL;
  if (!err)
    err = sw_renderer_encoding(ce->r, fr.f.axis, &e, diag);
  if (!err)
    err = sw_frame_prepare(&fr, &sc, e, diag);
  if (err)
    goto done;
  const int H = fr.f.height, W = fr.f.width;
  const int nblocks = (H + SW_COMPOSITE_BLOCK - 1) / SW_COMPOSITE_BLOCK;
  const int step = nblocks > SW__COST_BLOCKS ? (nblocks + SW__COST_BLOCKS - 1) / SW__COST_BLOCKS : 1;
  terms = malloc((size_t)SW_COST_TERMS * (size_t)(H > 0 ? H : 1) * sizeof *terms);
  x = malloc((size_t)SW_COST_TERMS * (size_t)(nblocks > 0 ? nblocks : 1) * sizeof *x);
  ms = malloc((size_t)(nblocks > 0 ? nblocks : 1) * sizeof *ms);
  scr.alpha = malloc((size_t)SW_COMPOSITE_BLOCK * (size_t)W * sizeof *scr.alpha + 1);
  scr.next = malloc((size_t)SW_COMPOSITE_BLOCK * ((size_t)W + 1) * sizeof *scr.next + 8);
  if (!terms || !x || !ms || !scr.alpha || !scr.next) {
    err = sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory for the cost calibration");
    goto done;
  }
  sw_partition_cost_terms(e, &fr.f, fr.place, sc.substeps, terms);
  size_t n = 0;
  for (int b = 0; b < nblocks; b += step) {
    const int v0 = b * SW_COMPOSITE_BLOCK;
    const int v1 = v0 + SW_COMPOSITE_BLOCK < H ? v0 + SW_COMPOSITE_BLOCK : H;
    double best = 0.0;
    for (int k = 0; k < SW__COST_REPS; k++) {
      sw_composite_stats st;
      memset(&st, 0, sizeof st);
      const double t0 = sw__thread_ms();
      sw_composite_rows(&fr.job, v0, v1, fr.inter, NULL, &scr, &st);
      const double t = sw__thread_ms() - t0;
      best = k == 0 || t < best ? t : best;
    }
    for (int t = 0; t < SW_COST_TERMS; t++) {
      double s = 0.0;
      for (int v = v0; v < v1; v++)
        s += terms[(size_t)t * (size_t)H + (size_t)v];
      x[n * SW_COST_TERMS + (size_t)t] = s;
    }
    ms[n++] = best;
  }
  /* A fit that fails (no samples in view, a clock that did not move)
   * leaves the samples alone: what the planner did before. */
  sw_diag ignored = { "" };
  if (sw_cost_fit(out, x, ms, n, NULL, &ignored) != 0)
    sw_cost_model_samples(out);
done:
  free(terms);
  free(x);
  free(ms);
  free(scr.alpha);
  free(scr.next);
  sw_frame_destroy(&fr);
  return err;
}

const sw_cost_model *
sw_cengine_cost_model(const sw_cengine *ce, int axis)
{
  return axis >= 0 && axis < 3 ? &ce->cost[axis] : NULL;
}
