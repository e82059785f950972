/* sw_volpack.h: Lacroute's VolPack behind the same scene, for side-by-side
 * benchmarks (bench --with-volpack).  Built only by `make bench-volpack`,
 * which defines SW_WITH_VOLPACK and links Debian's libvolpack1-dev.
 *
 * sw_vp_create classifies and encodes the volume for VolPack (its
 * preprocessing, timed); sw_vp_render renders a view of SCENE.md's camera
 * into an image of the view's size and tf->channels channels.  The camera
 * mapping and where VolPack's model differs from SCENE.md are described in
 * the source and the README.
 */
#ifndef SW_VOLPACK_H
#define SW_VOLPACK_H

#include "sw_camera.h"
#include "sw_error.h"
#include "sw_image.h"
#include "sw_tf.h"
#include "sw_volume.h"

typedef struct sw_vp sw_vp;

int sw_vp_create(sw_vp **out, const sw_volume *vol, const sw_tf *tf, int shade,
                 sw_diag *diag);
/* Milliseconds spent in VolPack's classification and encoding. */
double sw_vp_preprocess_ms(const sw_vp *vp);
/* The same span in CPU time (sw_cpu_ms). */
double sw_vp_preprocess_cpu_ms(const sw_vp *vp);
/* Bytes of VolPack's classified volume, if it reports it (0 otherwise). */
size_t sw_vp_encoding_bytes(const sw_vp *vp);
int sw_vp_render(sw_vp *vp, const sw_view *view, sw_image **out, sw_diag *diag);
void sw_vp_free(sw_vp *vp);   /* accepts NULL */

#endif
