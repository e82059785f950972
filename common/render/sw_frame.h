/* sw_frame.h: one frame's set-up, the same for the serial renderer and a
 * cluster worker.
 *
 * From a view and the scene (volume shape, classifier, render settings), a
 * frame gets its camera and factorization, its slice placements, its sample
 * step and the opacity tables for that step, its intermediate image and the
 * composite job that reads them all.  The sw_frame owns those buffers and
 * keeps them from frame to frame: they grow through sw_grow, and the tables
 * are rebuilt only when the step changes.  The serial renderer
 * (sw_renderer.h) and the worker engine (sw_wengine.h) differ only in where
 * the encoding comes from and in which scanlines they composite.
 */
#ifndef SW_FRAME_H
#define SW_FRAME_H

#include <stddef.h>

#include "sw_camera.h"
#include "sw_classify.h"
#include "sw_composite.h"
#include "sw_factor.h"

/* What of the scene shapes its frames. */
typedef struct sw_frame_scene {
  size_t dims[3];
  double spacing[3];
  const sw_classifier *cls;   /* outlives the frames that use it */
  int depth;                  /* encoding depth: 2 when substeps > 1, else 1 */
  int substeps;               /* samples per slab, >= 1 */
  int shade;
  double supersample;         /* >= 1 */
  double stop_alpha;          /* (0, 1] */
  int rotated;                /* the patient frame or an up (sw_orient.h) */
  double rot[3][3];           /* then the world rotation, sw_orient_rotation */
  int cropped;                /* a crop (sw_volume_crop): its placement */
  double crop_centre[3], crop_diag;
  int mode;                   /* sw_mip.h's sw_mode: 0 composites */
  int nclip;                  /* clip planes (sw_volume.h's nclip, clip) */
  double clip[SW_CLIP_MAX][4];
} sw_frame_scene;

typedef struct sw_frame {
  sw_factor f;                /* the current view's factorization */
  double step;                /* world distance between samples */
  sw_composite_job job;       /* reads f, place, the tables and the encoding */
  float *inter;               /* f.width * f.height * channels */
  size_t inter_cap;
  sw_slice_place *place;      /* f.n[2] */
  size_t place_cap;
  float *tab_full, *tab_half; /* bins * (1 + channels) each, for tab_step */
  size_t tab_cap;
  double tab_step;            /* < 0: no tables yet */
} sw_frame;

void sw_frame_init(sw_frame *fr);
void sw_frame_destroy(sw_frame *fr);   /* accepts an initialised, unused frame */
/* The classifier changed (a new scene): the next frame builds its tables
 * again. */
void sw_frame_new_scene(sw_frame *fr);

/* The camera and factorization of view, and f->n[2] slice placements into
 * place unless it is NULL (the caller provides room for the largest
 * dimension, at least 2). */
int sw_frame_factor(sw_factor *f, sw_slice_place *place, const sw_frame_scene *sc,
                    const sw_view *view, sw_diag *diag);

/* Starts a frame: factors view into fr->f and places its slices.  The
 * caller then finds the encoding of fr->f.axis. */
int sw_frame_begin(sw_frame *fr, const sw_frame_scene *sc, const sw_view *view,
                   sw_diag *diag);
/* With enc, the encoding of fr->f.axis: the step, the tables, room for the
 * intermediate image, and fr->job for the whole volume (a partial render
 * narrows its layer or row range), its clip planes taken to the
 * intermediate image's coordinates. */
int sw_frame_prepare(sw_frame *fr, const sw_frame_scene *sc, const sw_encoding *enc,
                     sw_diag *diag);

#endif
