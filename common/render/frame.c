/* frame.c: one frame's camera, factorization, step, tables, slice
 * placements and composite job (see sw_frame.h). */
#include "sw_frame.h"
#include "sw_mip.h"

#include <stdlib.h>
#include <string.h>

void
sw_frame_init(sw_frame *fr)
{
  memset(fr, 0, sizeof *fr);
  fr->tab_step = -1.0;
}

void
sw_frame_destroy(sw_frame *fr)
{
  free(fr->inter);
  free(fr->place);
  free(fr->tab_full);
  free(fr->tab_half);
  sw_frame_init(fr);
}

void
sw_frame_new_scene(sw_frame *fr)
{
  fr->tab_step = -1.0;
}

int
sw_frame_factor(sw_factor *f, sw_slice_place *place, const sw_frame_scene *sc,
                const sw_view *view, sw_diag *diag)
{
  sw_camera cam;
  int err = sw_camera_setup_place(&cam, view, sc->dims, sc->spacing,
                                  sc->rotated ? sc->rot : NULL,
                                  sc->cropped ? sc->crop_centre : NULL, sc->crop_diag, diag);
  if (err)
    return err;
  if ((err = sw_factor_view(f, &cam, sc->dims, sc->spacing, sc->supersample, diag)) != 0)
    return err;
  if (place != NULL)
    for (size_t k = 0; k < f->n[2]; k++)
      sw_factor_slice(f, k, &place[k]);
  return 0;
}

int
sw_frame_begin(sw_frame *fr, const sw_frame_scene *sc, const sw_view *view, sw_diag *diag)
{
  int err = sw_frame_factor(&fr->f, NULL, sc, view, diag);
  if (err)
    return err;
  if (sw_grow((void **)&fr->place, &fr->place_cap, fr->f.n[2], sizeof *fr->place))
    return sw_diag_set(diag, SW_ENOMEM, "frame: out of memory for %zu slices", fr->f.n[2]);
  for (size_t k = 0; k < fr->f.n[2]; k++)
    sw_factor_slice(&fr->f, k, &fr->place[k]);
  return 0;
}

/* tab_step of a projection's table (steps are positive, -1 is none yet). */
#define SW__TAB_PROJECTION (-2.0)

/* The tables for the frame's step, rebuilt only when the step changes. */
static int
sw__frame_tables(sw_frame *fr, const sw_classifier *cls, int mode, sw_diag *diag)
{
  /* A projection's table does not depend on the step: built once a scene. */
  const double key = mode != SW_MODE_COMPOSITE ? SW__TAB_PROJECTION : fr->step;
  if (fr->tab_step == key)
    return 0;
  size_t n = cls->bins * (1 + (size_t)cls->channels), cap = fr->tab_cap;
  if (sw_grow((void **)&fr->tab_full, &cap, n, sizeof(float)) ||
      sw_grow((void **)&fr->tab_half, &fr->tab_cap, n, sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "frame: out of memory for tables");
  if (mode != SW_MODE_COMPOSITE)
    sw_mip_table(cls, fr->tab_full);
  else
    sw_classifier_tables(cls, fr->step, fr->tab_full, fr->tab_half);
  fr->tab_step = key;
  return 0;
}

/* The scene's planes (world, n . p + d >= 0) as functions of the
 * intermediate image's (u, v) and the slice position kpos: pixel u of
 * scanline v in the sample plane at kpos sees render index
 * (u inv0 + org0 + kpos sh0, v inv1 + org1 + kpos sh1, kpos) (sw_factor.h),
 * world position (index - (n - 1) / 2) * spacing along each axis. */
static void
sw__frame_clip(sw_composite_job *job, const sw_frame_scene *sc, const sw_factor *f)
{
  job->nclip = sc->nclip;
  for (int i = 0; i < sc->nclip; i++) {
    double m[3], h[3];
    for (int a = 0; a < 3; a++) {
      m[a] = sc->clip[i][f->perm[a]] * sc->spacing[f->perm[a]];
      h[a] = ((double)f->n[a] - 1.0) / 2.0;
    }
    double *c = job->clip[i];
    c[0] = m[0] / f->scale[0];
    c[1] = m[1] / f->scale[1];
    c[2] = m[0] * f->sh[0] + m[1] * f->sh[1] + m[2];
    c[3] = m[0] * (f->org[0] - h[0]) + m[1] * (f->org[1] - h[1]) - m[2] * h[2] + sc->clip[i][3];
  }
}

int
sw_frame_prepare(sw_frame *fr, const sw_frame_scene *sc, const sw_encoding *enc, sw_diag *diag)
{
  const sw_factor *f = &fr->f;
  const int ch = sc->cls->channels;
  fr->step = sc->depth == 2 ? f->delta / sc->substeps : f->delta;
  int err = sw__frame_tables(fr, sc->cls, sc->mode, diag);
  if (err)
    return err;
  size_t inter_n = (size_t)f->width * (size_t)f->height * (size_t)ch;
  if (sw_grow((void **)&fr->inter, &fr->inter_cap, inter_n, sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "frame: out of memory for a %dx%d intermediate image",
                       f->width, f->height);
  fr->job = (sw_composite_job){
    .enc = enc, .f = f, .place = fr->place,
    .tab_full = fr->tab_full, .tab_half = fr->tab_half,
    .channels = ch, .shade = sc->shade, .substeps = sc->substeps,
    .tscale = sc->cls->tscale, .stop_alpha = (float)sc->stop_alpha,
    .eye = { (float)f->eye[0], (float)f->eye[1], (float)f->eye[2] },
    .mode = sc->mode,
  };
  sw__frame_clip(&fr->job, sc, f);
  return 0;
}
