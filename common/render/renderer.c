/* renderer.c: the serial (multithreaded) renderer: the classifier, the
 * lazily built encodings, the frame's buffers (sw_frame.h) and the threads
 * that composite and warp (see sw_renderer.h). */
#include "sw_renderer.h"
#include "sw_frame.h"
#include "sw_mip.h"
#include "sw_pool.h"
#include "sw_rowext.h"
#include "sw_now.h"
#include "sw_orient.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define SW__MAX_THREADS 64

struct sw_renderer {
  const sw_volume *vol;
  sw_render_opts opts;
  int threads;
  sw_classifier cls;
  sw_encoding *enc[3];   /* this renderer's depth: 1, or 2 when substeps > 1 */
  sw_rowext *ext[3];     /* where enc's rows hold anything, for the walk (composite mode) */
  sw_encode_cache cache; /* the volume's codes and gradients while some axis is still to encode */
  int depth;
  sw_render_stats stats;
  sw_frame_scene scene;  /* what shapes its frames */
  sw_frame fr;           /* the frame's buffers, kept from frame to frame */
  sw_pool *pool;
};

int
sw_renderer_create(sw_renderer **out, const sw_volume *vol, const sw_tf *tf,
                   const sw_render_opts *opts, sw_diag *diag)
{
  *out = NULL;
  sw_renderer *r = calloc(1, sizeof *r);
  if (r == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "renderer: out of memory");
  r->vol = vol;
  if (opts != NULL)
    r->opts = *opts;
  if (r->opts.stop_alpha == 0.0)
    r->opts.stop_alpha = SW_DEFAULT_STOP_ALPHA;
  if (r->opts.substeps == 0)
    r->opts.substeps = 1;
  if (r->opts.substeps < 1 || r->opts.substeps > 16) {
    int n = r->opts.substeps;
    free(r);
    return sw_diag_set(diag, SW_ERANGE, "renderer: substeps %d is outside [1, 16]", n);
  }
  r->depth = r->opts.substeps > 1 ? 2 : 1;
  if (r->opts.supersample == 0.0)
    r->opts.supersample = 1.0;
  if (!(r->opts.supersample >= 1.0 && r->opts.supersample <= 16.0)) {
    double ss = r->opts.supersample;
    free(r);
    return sw_diag_set(diag, SW_ERANGE, "renderer: supersample %g is outside [1, 16]", ss);
  }
  const int mode = r->opts.mode;
  if (mode < 0 || mode >= SW_MODE_LAST) {
    free(r);
    return sw_diag_set(diag, SW_EINVAL, "renderer: projection mode %d is unknown", mode);
  }
  if (mode != SW_MODE_COMPOSITE && r->opts.shade) {
    free(r);
    return sw_diag_set(diag, SW_EINVAL, "renderer: shading does not apply to %s (SCENE.md); "
                       "drop --shade or the mode", sw_mode_name(mode));
  }
  double stop = r->opts.stop_alpha;
  if (!(stop > 0.0 && stop <= 1.0)) {
    free(r);
    return sw_diag_set(diag, SW_ERANGE, "renderer: early-termination opacity %g is outside (0, 1]",
                       stop);
  }
  int nt = r->opts.threads;
  if (nt <= 0) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    nt = n > 0 ? (int)n : 1;
  }
  r->threads = nt > SW__MAX_THREADS ? SW__MAX_THREADS : nt;
  if (sw_pool_create(&r->pool, r->threads, diag) != 0) {
    free(r);
    return SW_ENOMEM;
  }
  double t0 = sw_now_ms();
  int err = sw_classifier_init(&r->cls, vol, tf, r->opts.tf_bins, diag);
  if (err) {
    sw_pool_free(r->pool);
    free(r);
    return err;
  }
  r->stats.classify_ms = sw_now_ms() - t0;
  r->stats.axis = -1;
  r->scene = (sw_frame_scene){
    .dims = { vol->dims[0], vol->dims[1], vol->dims[2] },
    .spacing = { vol->spacing[0], vol->spacing[1], vol->spacing[2] },
    .cls = &r->cls, .depth = r->depth, .substeps = r->opts.substeps, .shade = r->opts.shade,
    .supersample = r->opts.supersample, .stop_alpha = r->opts.stop_alpha,
    .mode = r->opts.mode,
  };
  /* clinical: the patient frame (sw_orient.h) turns the camera. */
  r->scene.rotated = sw_orient_rotated(vol);
  sw_orient_rotation(vol, r->scene.rot);
  r->scene.cropped = vol->cropped;
  memcpy(r->scene.crop_centre, vol->crop_centre, sizeof r->scene.crop_centre);
  r->scene.crop_diag = vol->crop_diag;
  r->scene.nclip = vol->nclip;
  memcpy(r->scene.clip, vol->clip, sizeof r->scene.clip);
  sw_frame_init(&r->fr);
  *out = r;
  return 0;
}

void
sw_renderer_free(sw_renderer *r)
{
  if (r == NULL)
    return;
  for (int a = 0; a < 3; a++)
    sw_encoding_free(r->enc[a]);
  for (int a = 0; a < 3; a++)
    sw_rowext_free(r->ext[a]);
  sw_classifier_destroy(&r->cls);
  sw_encode_cache_free(&r->cache);
  sw_frame_destroy(&r->fr);
  sw_pool_free(r->pool);
  free(r);
}

int
sw_renderer_prepare_axis(sw_renderer *r, int axis, sw_diag *diag)
{
  if (axis < 0 || axis > 2)
    return sw_diag_set(diag, SW_EINVAL, "renderer: axis %d", axis);
  if (r->enc[axis] != NULL)
    return 0;
  double t0 = sw_now_ms();
  /* The cache serves every axis; it goes once all three are built. */
  int err = r->opts.mode != SW_MODE_COMPOSITE
                ? sw_mip_encoding_build(&r->enc[axis], r->vol, &r->cls, axis, r->depth,
                                        r->threads, &r->cache, diag)
                : sw_encoding_build_mt(&r->enc[axis], r->vol, &r->cls, axis, r->depth,
                                       r->opts.shade, r->threads, &r->cache, diag);
  if (r->enc[0] && r->enc[1] && r->enc[2])
    sw_encode_cache_free(&r->cache);
  if (err == 0 && r->opts.mode == SW_MODE_COMPOSITE)
    err = sw_rowext_build(&r->ext[axis], r->enc[axis], diag);
  if (err)
    return err;
  r->stats.encode_ms[axis] = sw_now_ms() - t0;
  r->stats.encode_bytes[axis] = sw_encoding_bytes(r->enc[axis]);
  r->stats.encode_cols[axis] = r->enc[axis] != NULL ? r->enc[axis]->ncols : 0;
  return 0;
}

const sw_render_stats *
sw_renderer_stats(const sw_renderer *r)
{
  return &r->stats;
}

int
sw_renderer_threads(const sw_renderer *r)
{
  return r->threads;
}

/* *out with the view's size and the classifier's channels: reused when it
 * has them, else created. */
static int
sw__output(sw_renderer *r, const sw_view *view, sw_image **out, sw_diag *diag)
{
  int ch = r->cls.channels;
  if (*out != NULL && ((*out)->width != view->width || (*out)->height != view->height ||
                       (*out)->channels != ch)) {
    sw_image_free(*out);
    *out = NULL;
  }
  if (*out == NULL)
    return sw_image_create(out, view->width, view->height, ch, diag);
  return 0;
}

int
sw_renderer_render(sw_renderer *r, const sw_view *view, sw_image **out,
                   sw_diag *diag)
{
  double t0 = sw_now_ms();
  sw_pool_wake(r->pool);   /* their wake-up overlaps the set-up */
  sw_frame *fr = &r->fr;
  int err = sw_frame_begin(fr, &r->scene, view, diag);
  if (err)
    return err;
  const int axis = fr->f.axis;
  if ((err = sw_renderer_prepare_axis(r, axis, diag)) != 0 ||
      (err = sw_frame_prepare(fr, &r->scene, r->enc[axis], diag)) != 0 ||
      (err = sw__output(r, view, out, diag)) != 0)
    return err;
  fr->job.ext = r->ext[axis];
  double t1 = sw_now_ms();

  sw_composite_stats total;
  if ((err = sw_pool_render(r->pool, &fr->job, fr->inter, *out, &total, diag)) != 0)
    return err;
  double t3 = sw_now_ms();
  const sw_pool_timing *tm = sw_pool_last_timing(r->pool);
  double t2 = t1 + tm->composite_ms < t3 ? t1 + tm->composite_ms : t3;

  r->stats.axis = axis;
  r->stats.inter_width = fr->f.width;
  r->stats.inter_height = fr->f.height;
  r->stats.factor_ms = t1 - t0;
  r->stats.composite_ms = t2 - t1;
  r->stats.warp_ms = t3 - t2;
  r->stats.total_ms = t3 - t0;
  r->stats.idle_ms = tm->idle_ms;
  r->stats.late_ms = tm->late_ms;
  r->stats.wait_ms = tm->wait_ms;
  r->stats.comp = total;
  sw_pool_cpu(r->pool, 0, &r->stats.composite_cpu_max_ms, &r->stats.composite_cpu_ms);
  sw_pool_cpu(r->pool, 1, &r->stats.warp_cpu_max_ms, &r->stats.warp_cpu_ms);
  return 0;
}

const sw_classifier *
sw_renderer_classifier(const sw_renderer *r)
{
  return &r->cls;
}

const sw_volume *
sw_renderer_volume(const sw_renderer *r)
{
  return r->vol;
}

const sw_render_opts *
sw_renderer_opts(const sw_renderer *r)
{
  return &r->opts;
}

int
sw_renderer_depth(const sw_renderer *r)
{
  return r->depth;
}

int
sw_renderer_encoding(sw_renderer *r, int axis, const sw_encoding **out, sw_diag *diag)
{
  int err = sw_renderer_prepare_axis(r, axis, diag);
  *out = err ? NULL : r->enc[axis];
  return err;
}

int
sw_renderer_factor(const sw_renderer *r, const sw_view *view, sw_factor *f,
                   sw_slice_place *place, sw_diag *diag)
{
  return sw_frame_factor(f, place, &r->scene, view, diag);
}

int
sw_renderer_warp(sw_renderer *r, const sw_view *view, const sw_factor *f,
                 const float *inter, sw_image **out, sw_diag *diag)
{
  int err = sw__output(r, view, out, diag);
  if (err)
    return err;
  sw_pool_warp(r->pool, f, inter, r->cls.channels, *out);
  return 0;
}
