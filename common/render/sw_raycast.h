/* sw_raycast.h: the reference ray caster, SCENE.md's exact image in the limit.
 *
 * For every pixel it intersects the pixel's ray with the volume box (closed;
 * single-sample axes are slabs one spacing thick) and with the kept sides
 * of the volume's clip planes (sw_clip.h), samples the trilinear
 * scalar field at the midpoints of equal steps no longer than opts->step,
 * applies the transfer function exactly after reconstruction, corrects the
 * opacity for the step and composites front to back in double precision.
 * Empty space is skipped with a min/max brick grid, which changes no sample
 * (samples stay on the same regular positions).  Slow by design: it is the
 * yardstick the fast renderers are measured against.
 */
#ifndef SW_RAYCAST_H
#define SW_RAYCAST_H

#include "sw_camera.h"
#include "sw_error.h"
#include "sw_image.h"
#include "sw_tf.h"
#include "sw_volume.h"

typedef struct sw_raycast_opts {
  double step;        /* world units; 0 means 1/8 of the smallest spacing */
  double stop_alpha;  /* early termination; 0 means 1 - 1e-6 */
  int shade;          /* SCENE.md headlight shading */
  int threads;        /* 0 means all cores */
  int mode;           /* sw_mip.h's sw_mode: 0 composites; MIP (MinIP) takes
                         the exact supremum (infimum) of the trilinear field
                         along the ray, cell by cell (no step; not with shade) */
} sw_raycast_opts;

/* Renders the view into a new image of tf->channels channels. */
int sw_raycast_render(sw_image **out, const sw_volume *vol, const sw_tf *tf,
                      const sw_view *view, const sw_raycast_opts *opts,
                      sw_diag *diag);

#endif
