/* sw_camera.h: SCENE.md's orthographic camera, shared by every renderer.
 *
 * A camera is an azimuth and an elevation (degrees), an image size and a zoom.
 * sw_camera_setup derives the eye vector c, the right and up vectors r and u,
 * the ray direction d = -c and the image extent for a given volume box, so
 * that the shear-warp renderer, the reference ray caster and the cluster all
 * place pixel (px, py) on the same world-space ray.
 */
#ifndef SW_CAMERA_H
#define SW_CAMERA_H

#include "sw_error.h"
#include "sw_volume.h"

typedef struct sw_view {
  double azimuth, elevation;   /* degrees */
  int width, height;           /* pixels, >= 1 */
  double zoom;                 /* > 0; 1 shows the whole volume */
} sw_view;

typedef struct sw_camera {
  sw_view view;
  double c[3];   /* toward the eye */
  double r[3];   /* image right */
  double u[3];   /* image up, c x r */
  double d[3];   /* ray direction, -c */
  double diag;   /* D, the volume box diagonal (SCENE.md) */
  double extent_w, extent_h;   /* world units covered by the image */
} sw_camera;

/* Checks the view (finite angles, sizes >= 1, zoom > 0) and fills cam. */
int sw_camera_setup(sw_camera *cam, const sw_view *view, const size_t dims[3],
                    const double spacing[3], sw_diag *diag);

/* World point P of pixel (px, py)'s ray in the plane through the centre.
 * px, py may be fractional: pixel centres are at integer + 0.5 in SCENE.md,
 * this takes the continuous image coordinate (so the centre of pixel 0 is 0.5). */
void sw_camera_ray_origin(const sw_camera *cam, double x, double y, double p[3]);

#endif
