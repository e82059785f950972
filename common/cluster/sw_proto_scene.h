/* sw_proto_scene.h: the messages that give a worker its data
 * (proto_scene.c): SCENE, ROWS and DROP_ROWS, all from the coordinator.
 *
 * A decoded message owns what it points to (free it with its sw_proto_*_free);
 * a message built for encoding points at the caller's data and is not freed.
 */
#ifndef SW_PROTO_SCENE_H
#define SW_PROTO_SCENE_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_error.h"
#include "sw_msgbuf.h"
#include "sw_wire.h"

/* The scene: the volume's shape, the classifier's per-bin transfer function
 * (the worker derives its opacity-corrected per-view tables from it) and the
 * render settings.  Decoded alpha and color are owned by the message. */
typedef struct sw_msg_scene {
  uint32_t dims[3];        /* 1..SW_PROTO_MAX_DIM each */
  double spacing[3];       /* > 0, finite */
  sw_scalar_type type;
  /* Classifier (sw_classify.h): */
  int channels;            /* 1 or 3 */
  uint32_t bins;           /* 1..SW_CLASSIFY_MAX_BINS (1 exactly when qmax == 0) */
  double vmin, qscale;     /* finite; qscale > 0 */
  uint32_t qmax;           /* <= 65535 */
  float tscale;            /* must equal (float)((bins - 1) / qmax), 0 when qmax == 0 */
  double *alpha;           /* bins, in [0, 1] */
  float *color;            /* bins * channels, in [0, 1] */
  /* Render settings: */
  int shade;               /* 0 or 1 */
  int depth;               /* encoding depth, 1 or 2 */
  int substeps;            /* 1..256 */
  double stop_alpha;       /* (0, 1] */
  double supersample;      /* [1, 64] */
  /* The world rotation (sw_orient.h), sent after the tables only when
   * rotated, so an unrotated scene's bytes are as before: */
  int rotated;             /* 0 or 1 */
  double rot[3][3];        /* orthonormal (checked by the camera) */
  /* A crop's placement (sw_volume_crop), 4 doubles after the rotation, only
   * when cropped: */
  int cropped;
  double crop_centre[3], crop_diag;   /* finite; crop_diag > 0 */
  /* The projection mode (sw_mip.h's sw_mode), after the crop only when it
   * is not composite: u32 tag "MODE" (0x4d4f4445), u32 mode (1 MIP, 2
   * MinIP); a projection has no shading. */
  int mode;
  /* Clip planes (sw_volume.h's nclip, clip), appended last, only when
   * there are some: nclip * 4 doubles, then u32 nclip (so the block is
   * found from the end: 4 bytes over a multiple of 8). */
  int nclip;                          /* 0..SW_CLIP_MAX */
  double clip[SW_CLIP_MAX][4];        /* finite, normals not zero */
} sw_msg_scene;

/* Fills the classifier fields of m from c; alpha and color point at c's
 * arrays (for encoding; do not free m afterwards). */
void sw_proto_scene_set_classifier(sw_msg_scene *m, const sw_classifier *c);
/* Builds a full classifier (with its nz tables) from a decoded scene;
 * release it with sw_classifier_destroy. */
int sw_proto_scene_classifier(sw_classifier *out, const sw_msg_scene *m,
                              sw_diag *diag);

/* A set of encoding rows.  Payload: u8 axis, u8 depth, u8 grad, u8 0,
 * u32 n[3], u32 count, u32 raw_len, then a zlib stream of raw_len bytes
 * holding, per row in strictly increasing index order: u32 index, u32 nruns,
 * u32 ncols, (u32 start, u32 len) * nruns, u16 codes * (ncols * 2 * depth),
 * when grad is set (shading) u16 gradient direction codes * (ncols * 2 *
 * depth), then u8 gradient length codes * (ncols * 2 * depth) padded with
 * zeros to a multiple of 4 bytes (sw_classify.h: every value is a code).
 * Decoded rows point into body (4-byte aligned, host byte order), which the
 * message owns; a receiver may keep the body by taking the pointer and
 * setting it to NULL before sw_proto_rows_free. */
typedef struct sw_msg_rows {
  int axis, depth, grad;
  uint32_t n[3];           /* render-grid sizes (sw_encoding n), 2..SW_PROTO_MAX_DIM */
  uint32_t count;
  uint32_t *index;         /* count row indices, < nrows, increasing */
  sw_enc_row *rows;        /* count rows */
  void *body;
  size_t body_len;
} sw_msg_rows;

/* Rows of an axis-`axis` encoding at this depth and n (the encoding's nrows). */
uint64_t sw_proto_rows_nrows(const uint32_t n[3], int depth);
/* Checks decoded rows against the scene they belong to: n against the dims
 * for their axis, depth, gradient codes against shading, and every code against
 * the classifier's qmax (so table lookups stay in bounds). */
int sw_proto_rows_check(const sw_msg_rows *m, const sw_msg_scene *scene,
                        sw_diag *diag);

typedef struct sw_msg_drop_rows {
  int axis;
  uint32_t count;
  uint32_t *index;         /* count, strictly increasing; owned */
} sw_msg_drop_rows;

/* Encoders append one complete message to b (nothing on failure).  level is
 * a zlib level (-1 default, 0..9).  Decoders read exactly one payload of n
 * bytes (trailing bytes are an error) and fill *out; on failure *out holds
 * nothing to free.  The frees accept zeroed structs. */
int sw_proto_encode_scene(sw_msgbuf *b, uint32_t id, const sw_msg_scene *m, sw_diag *diag);
/* Rows index[0..count) (strictly increasing) of e, with gradient codes when
 * with_grad is set (every non-empty row must then have them). */
int sw_proto_encode_rows(sw_msgbuf *b, uint32_t id, const sw_encoding *e,
                         const uint32_t *index, size_t count, int with_grad,
                         int level, sw_diag *diag);
/* The same message, its body joined from rows deflated once and kept in c
 * (sw_rowz.h); with store set, the rows c does not hold deflated go as
 * stored blocks, not deflated (a link faster than the compressor). */
struct sw_rowz;
int sw_proto_encode_rows_cached(sw_msgbuf *b, uint32_t id, const sw_encoding *e,
                                const uint32_t *index, size_t count, int with_grad,
                                int store, struct sw_rowz *c, sw_diag *diag);
/* One row's bytes in the ROWS body above (index, counts, runs, codes and,
 * with grad, its gradient codes): their size, and written at p. */
size_t sw_proto_row_raw(const sw_enc_row *row, int depth, int grad);
void sw_proto_row_put(uint8_t *p, uint32_t index, const sw_enc_row *row, int depth, int grad);
int sw_proto_encode_drop_rows(sw_msgbuf *b, uint32_t id, const sw_msg_drop_rows *m, sw_diag *diag);

int sw_proto_decode_scene(sw_msg_scene *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_rows(sw_msg_rows *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_drop_rows(sw_msg_drop_rows *out, const uint8_t *p, size_t n, sw_diag *diag);

void sw_proto_scene_free(sw_msg_scene *m);
void sw_proto_rows_free(sw_msg_rows *m);
void sw_proto_drop_rows_free(sw_msg_drop_rows *m);

#endif
