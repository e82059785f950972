/* sw_proto_frame.h: a frame's job and its answer (proto_frame.c): FRAME,
 * from the coordinator, and STRIP, from a worker (to the coordinator, or to
 * its binary-swap partner).
 *
 * A decoded message owns what it points to (free it with its sw_proto_*_free);
 * a message built for encoding points at the caller's data and is not freed.
 */
#ifndef SW_PROTO_FRAME_H
#define SW_PROTO_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include "sw_camera.h"
#include "sw_error.h"
#include "sw_msgbuf.h"
#include "sw_wire.h"

typedef struct sw_strip_range {
  uint32_t v0, v1;         /* intermediate scanlines [v0, v1), v0 < v1 */
} sw_strip_range;

/* What a FRAME asks for: strips of the final intermediate image (sheared
 * partitions, merged), or partial images with opacity over a range of the
 * encoding's layers (m1: slice partition) or of its cell rows (m2: volume
 * partition), which the coordinator composites with "over".  Partial
 * strips carry channels + 1 values per pixel: the colour, then A. */
typedef enum {
  SW_FRAME_SHEARED = 0,
  SW_FRAME_LAYERS = 1,
  SW_FRAME_ROWS = 2,
  /* m1 with binary swap: a partial image over layers [lo, hi), composited
   * among the workers `ranks` (rank 0 nearest the eye) over their peer
   * connections; the worker answers one partial STRIP, the region it owns
   * after the last round (sw_bswap_region). */
  SW_FRAME_SWAP = 3
} sw_frame_mode;

/* FRAME flags (protocol 4; the u16 that was padding before). */
#define SW_FRAME_BANDS 1u   /* SHEARED only: answer each strip with a BAND, not a STRIP */
/* Protocol 5, any mode: the coordinator asks for its answers' zlib bodies
 * stored (level 0), its link taking raw bytes faster than deflating would
 * save (sw_cengine_set_link); without it, the worker's own level.  A worker
 * given an explicit level keeps it. */
#define SW_FRAME_STORED 2u
/* Protocol 6, any mode: its answers' bodies raw (SW_STRIP_BODY_RAW), no
 * zlib stream at all: asked instead of STORED where the link is faster than
 * any compressor (sw_cengine_strips_stored), so that neither end pays for
 * zlib's stored blocks (their copies, an adler32 of every byte).  A worker
 * given an explicit level keeps it. */
#define SW_FRAME_RAW 4u
#define SW_FRAME_FLAGS (SW_FRAME_BANDS | SW_FRAME_STORED | SW_FRAME_RAW)

/* A frame to render (the header id is the frame id).  Payload: f64
 * azimuth, f64 elevation, u32 width, u32 height, f64 zoom, u8 axis, u8 mode,
 * u16 flags, u32 lo, u32 hi (the layer or row range; 0 for sheared), u32
 * nstrips, (u32 v0, u32 v1) * nstrips; for SW_FRAME_SWAP only, then u32
 * nranks, u32 worker id * nranks. */
typedef struct sw_msg_frame {
  sw_view view;            /* finite angles, 1..65536 pixels, zoom > 0 */
  int axis;                /* principal axis the coordinator factored */
  int mode;                /* sw_frame_mode */
  unsigned flags;          /* SW_FRAME_FLAGS bits; SW_FRAME_BANDS only with SHEARED */
  uint32_t lo, hi;         /* [lo, hi) for SW_FRAME_LAYERS and SW_FRAME_ROWS */
  uint32_t nstrips;        /* <= SW_PROTO_MAX_STRIPS */
  sw_strip_range *strips;  /* increasing and disjoint; owned when decoded */
  /* SW_FRAME_SWAP only (else 0 and NULL): the worker ids (as in PEERS) in
   * depth order; nranks a power of two in 1..SW_PROTO_MAX_PEERS, ids
   * distinct; owned when decoded. */
  uint32_t nranks;
  uint32_t *ranks;
} sw_msg_frame;

/* A rendered strip of the intermediate image (the header id is the frame id).
 * Payload: u32 v0, v1, width, u8 channels, u8 body, 2 zero bytes, f64
 * render_ms, u64 samples, f64 cpu_ms, f64 cpu_share, then the body: the
 * width*channels*(v1-v0) f32, as a zlib stream (body SW_STRIP_BODY_ZLIB)
 * or as they are (SW_STRIP_BODY_RAW, protocol 6: exactly 4 bytes a float,
 * any other size is an error), or, from a worker the coordinator forked,
 * its place in that worker's shared ring (SW_STRIP_BODY_SHM: u64
 * position, u64 bytes), or run-coded (SW_STRIP_BODY_RUNS, protocol 7: the
 * floats with the pixels whose channels are all +0 left out, sw_zbody.h).
 * The body runs to the end, so the two fields of protocol 3 come after
 * the other fixed ones. */
#define SW_STRIP_BODY_ZLIB 0
#define SW_STRIP_BODY_RAW 1
#define SW_STRIP_BODY_SHM 2   /* sw_msg_strip.body: its place in a shared ring */
#define SW_STRIP_BODY_RUNS 3
#define SW_PROTO_MAX_CPU_MS 1e9        /* a strip's CPU time: days, not more */
#define SW_PROTO_MAX_CPU_SHARE 65536.0 /* cores: a worker's threads at most */

typedef struct sw_msg_strip {
  uint32_t v0, v1, width;
  int channels;            /* 1..4 */
  double render_ms;        /* >= 0, finite: the wall ms of its render and of
                              encoding the worker's previous STRIP (the
                              work each strip costs it, in a window) */
  uint64_t samples;
  float *data;             /* width*channels*(v1-v0), rows v0..v1-1, finite;
                              owned when decoded */
  /* What a CPU quota does to the worker (issue 11): the CPU time its
   * render threads spent on the strip, and the encoding of the previous
   * STRIP took (0: not measured), and the cores
   * its render may use under its cgroup's quota, its threads at most (0:
   * no quota).  A strip
   * cannot take less wall time than cpu_ms / cpu_share, and a change of
   * cpu_share is a change of the worker's speed, seen on its next strip. */
  double cpu_ms;           /* 0..SW_PROTO_MAX_CPU_MS, finite */
  double cpu_share;        /* 0..SW_PROTO_MAX_CPU_SHARE, finite */
  /* Where the body is (the byte after channels, zero before): a zlib
   * stream (SW_STRIP_BODY_ZLIB) or, from a worker the coordinator forked,
   * u64 position and u64 byte count of host-order floats in its shared
   * ring (SW_STRIP_BODY_SHM, sw_shmring.h).  Decoded with a shm body, data
   * (or a BAND's border) is NULL: the receiver finds the floats in the
   * ring (sw_shmring_read), and the count is checked to be the body's. */
  int body;
  uint64_t shm_pos;
  /* Decoded: the bytes its body takes run-coded (SW_STRIP_BODY_RUNS) or
   * would take, counted on a zlib body's floats (a raw or shm body: 4 a
   * float, none left out), so that the coordinator can price the run-coded
   * path before a worker sends one (cengine_link.c). */
  uint64_t runs_bytes;
} sw_msg_strip;

/* A sheared strip warped by its worker into its band of the final image
 * (sw_band.h), the answer to a FRAME with SW_FRAME_BANDS (the header id is
 * the frame id).  Payload: STRIP's fixed 48 bytes (strip.v0 .. cpu_share),
 * f64 warp_ms, u32 image_width, u32 image_height, u32 y0, u32 y1, then
 * (u32 x0, u32 x1) for each final row y0 .. y1 - 1, then the body (zlib,
 * raw or run-coded, as STRIP's body byte says) of
 * the strip's border rows (intermediate rows v0 and v1 - 1, one row when
 * v1 - v0 is 1: width*channels f32 each), then each row's pixels [x0, x1)
 * in row order (channels f32 each).  The pixels of the band outside the
 * runs are zero (the worker trims them), and the coordinator warps the
 * seams between strips from the border rows. */
typedef struct sw_band_run {
  uint32_t x0, x1;         /* x0 <= x1 <= image_width */
} sw_band_run;

typedef struct sw_msg_band {
  sw_msg_strip strip;      /* the strip's fields; strip.data unused (NULL) */
  double warp_ms;          /* the worker's warp and packing of it, >= 0, finite */
  uint32_t image_width, image_height;   /* the final image, 1..65536 */
  uint32_t y0, y1;         /* y0 <= y1 <= image_height */
  sw_band_run *runs;       /* y1 - y0; owned when decoded */
  /* Decoded: the border rows then the runs' pixels, one allocation owned by
   * border (pixels points into it), every value finite.  Encoding: border
   * points at the border rows, pixels is unused, and image is the final
   * image the runs index (image_width*channels floats a row). */
  float *border;
  float *pixels;
  const float *image;
} sw_msg_band;

/* Encoders append one complete message to b (nothing on failure).  level is
 * a zlib level (-1 default, 0..9), SW_PROTO_LEVEL_RAW (a raw body) or
 * SW_PROTO_LEVEL_RUNS (run-coded, or raw where that is smaller).
 * Decoders read exactly one payload of n bytes (trailing bytes are an
 * error) and fill *out; on failure *out holds nothing to free.  The frees
 * accept zeroed structs. */
int sw_proto_encode_band(sw_msgbuf *b, uint32_t frame_id, const sw_msg_band *m, int level,
                         sw_diag *diag);
int sw_proto_decode_band(sw_msg_band *out, const uint8_t *p, size_t n, sw_diag *diag);
void sw_proto_band_free(sw_msg_band *m);
/* Border rows of strip [v0, v1): 1 or 2. */
#define SW_BAND_BORDERS(v0, v1) ((v1) - (v0) > 1 ? 2 : 1)

int sw_proto_encode_frame(sw_msgbuf *b, uint32_t frame_id, const sw_msg_frame *m, sw_diag *diag);
/* m->data holds the strip's rows contiguously (width*channels floats each). */
int sw_proto_encode_strip(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m,
                          int level, sw_diag *diag);

/* The same messages with the body in a shared ring, written there by the
 * caller at pos: sw_proto_strip_bytes / sw_proto_band_bytes say how many
 * bytes (0 with diag set for a shape the encoder would refuse), and
 * sw_proto_band_body writes a BAND's body (border rows, then the runs'
 * pixels, host floats) to dst. */
size_t sw_proto_strip_bytes(const sw_msg_strip *m, sw_diag *diag);
size_t sw_proto_band_bytes(const sw_msg_band *m, sw_diag *diag);
void sw_proto_band_body(const sw_msg_band *m, float *dst);
int sw_proto_encode_strip_shm(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m,
                              uint64_t pos, sw_diag *diag);
int sw_proto_encode_band_shm(sw_msgbuf *b, uint32_t frame_id, const sw_msg_band *m,
                             uint64_t pos, sw_diag *diag);

int sw_proto_decode_frame(sw_msg_frame *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_strip(sw_msg_strip *out, const uint8_t *p, size_t n, sw_diag *diag);

void sw_proto_frame_free(sw_msg_frame *m);
void sw_proto_strip_free(sw_msg_strip *m);

#endif
