/* sw_proto.h: the cluster wire protocol, independent of any transport.
 *
 * A message is a 16-byte header and a payload, every field little-endian:
 *
 *   u32 magic 'SWP1' (0x31505753)  u16 version (1)  u16 type
 *   u32 length (payload bytes)     u32 id (request id; the frame id for FRAME and STRIP)
 *
 * This module owns the framing (a growable write buffer, a bounded reader,
 * the header check), one encoder and one validating decoder per message
 * type, an incremental stream decoder for bytes as a socket delivers them,
 * and the connection state machine that says which message may come next.
 * Nothing here touches a socket: the transport feeds bytes in and writes the
 * buffers out.
 *
 * Every length read from the wire is bounded before anything is allocated:
 * the header against a per-type maximum (sw_wire_max_payload) and the
 * connection's cap, counts against the bytes that remain and against the
 * declared dimensions, compressed bodies against the size their fields imply,
 * inflated with a hard output cap.  Decoders fail with SW_ETRUNC when the
 * payload ends early and SW_EPARSE (or SW_ERANGE, SW_ETOOBIG) when a field is
 * wrong, and never read past the payload.
 */
#ifndef SW_PROTO_H
#define SW_PROTO_H

#include <stddef.h>
#include <stdint.h>

#include "sw_camera.h"
#include "sw_classify.h"
#include "sw_error.h"

#define SW_PROTO_MAGIC 0x31505753u   /* "SWP1" read as a little-endian u32 */
#define SW_PROTO_VERSION 2          /* 2: mutual proofs over both nonces (sw_auth.h) */
#define SW_PROTO_HEADER_SIZE 16
#define SW_PROTO_NAME_MAX 64         /* worker name bytes */
#define SW_PROTO_TEXT_MAX 256        /* ERROR text bytes */
#define SW_PROTO_NONCE_SIZE 32
#define SW_PROTO_MAC_SIZE 32
#define SW_PROTO_MAX_DIM 65536       /* largest volume dimension (SCENE, ROWS) */
#define SW_PROTO_MAX_STRIPS 65536    /* strips in one FRAME */
#define SW_PROTO_MAX_SCANLINE (1u << 20)   /* intermediate scanlines and widths */
#define SW_PROTO_MAX_RAW ((size_t)1 << 30) /* largest inflated ROWS or STRIP body */
#define SW_PROTO_HOST_MAX 64         /* numeric address text in PEERS */
#define SW_PROTO_MAX_PEERS 256       /* entries in PEERS, ranks in a SWAP FRAME */

/* Message types.  Read from the wire as a u16 and range-checked against
 * (SW_MSG_UNKNOWN, SW_MSG_LAST) before anything dispatches on it. */
typedef enum {
  SW_MSG_UNKNOWN = 0,
  SW_MSG_HELLO,            /* W -> C */
  SW_MSG_CHALLENGE,        /* C -> W */
  SW_MSG_AUTH,             /* W -> C */
  SW_MSG_AUTH_OK,          /* C -> W */
  SW_MSG_AUTH_FAIL,        /* C -> W */
  SW_MSG_SCENE,            /* C -> W */
  SW_MSG_ROWS,             /* C -> W */
  SW_MSG_DROP_ROWS,        /* C -> W */
  SW_MSG_FRAME,            /* C -> W */
  SW_MSG_STRIP,            /* W -> C */
  SW_MSG_HEARTBEAT,        /* both */
  SW_MSG_CALIBRATE,        /* C -> W */
  SW_MSG_CALIBRATE_RESULT, /* W -> C */
  SW_MSG_ERROR,            /* both */
  SW_MSG_BYE,              /* both */
  SW_MSG_PEER_PORT,        /* W -> C: the port of its peer listener */
  SW_MSG_PEERS,            /* C -> W: where the other workers listen */
  SW_MSG_PEER_HELLO,       /* worker -> worker, from the one that connects */
  SW_MSG_PEER_AUTH,        /* worker <-> worker */
  SW_MSG_PEER_CHALLENGE,   /* worker -> worker, the acceptor's nonce */
  SW_MSG_LAST
} sw_msg_type;

/* Who may send a type (bit mask). */
#define SW_PROTO_FROM_WORKER 1
#define SW_PROTO_FROM_COORDINATOR 2

/* "HELLO", ...; "UNKNOWN" for a value out of range. */
const char *sw_wire_type_name(int type);
/* Largest and smallest payload a type may declare; 0 for an invalid type. */
uint32_t sw_wire_max_payload(int type);
uint32_t sw_wire_min_payload(int type);
/* SW_PROTO_FROM_* bits of a type; 0 for an invalid type. */
int sw_wire_direction(int type);

typedef struct sw_msg_header {
  uint32_t magic;
  uint16_t version;
  uint16_t type;     /* in (SW_MSG_UNKNOWN, SW_MSG_LAST) once parsed */
  uint32_t length;   /* within the type's [min, max] once parsed */
  uint32_t id;
} sw_msg_header;

/* Checks magic, version, type range and the type's payload bounds; nothing
 * is allocated.  SW_EPROTO for a foreign magic or version, SW_EPARSE for an
 * unknown type, SW_ETOOBIG / SW_EPARSE for a length outside the bounds. */
int sw_wire_parse_header(const uint8_t hdr[SW_PROTO_HEADER_SIZE],
                         sw_msg_header *out, sw_diag *diag);

/* ---- Writing -------------------------------------------------------------- */

/* A growable byte buffer holding zero or more complete messages (and at most
 * one open one).  Owned by the caller; reuse it frame after frame. */
typedef struct sw_msgbuf {
  uint8_t *p;
  size_t n, cap;
  size_t start;   /* offset of the open message's header */
  int open;       /* a message is begun and not finished */
  int err;        /* first failure while the message was built */
} sw_msgbuf;

void sw_msgbuf_init(sw_msgbuf *b);
void sw_msgbuf_free(sw_msgbuf *b);    /* accepts a zeroed buffer */
void sw_msgbuf_clear(sw_msgbuf *b);   /* drops the contents, keeps the memory */
int sw_msgbuf_reserve(sw_msgbuf *b, size_t extra);

/* Appends a header (length filled in by finish).  The put functions record
 * the first failure in b->err and return it; sw_msgbuf_finish reports it,
 * checks the payload against the type's bounds and fills the length.  On any
 * failure the open message is removed, so b holds only complete messages. */
int sw_msgbuf_begin(sw_msgbuf *b, int type, uint32_t id);
int sw_msgbuf_put_u8(sw_msgbuf *b, uint8_t v);
int sw_msgbuf_put_u16(sw_msgbuf *b, uint16_t v);
int sw_msgbuf_put_u32(sw_msgbuf *b, uint32_t v);
int sw_msgbuf_put_u64(sw_msgbuf *b, uint64_t v);
int sw_msgbuf_put_i32(sw_msgbuf *b, int32_t v);
int sw_msgbuf_put_f32(sw_msgbuf *b, float v);
int sw_msgbuf_put_f64(sw_msgbuf *b, double v);
int sw_msgbuf_put_bytes(sw_msgbuf *b, const void *p, size_t n);
int sw_msgbuf_finish(sw_msgbuf *b, sw_diag *diag);
/* Abandons the open message, if any. */
void sw_msgbuf_abort(sw_msgbuf *b);

/* ---- Reading -------------------------------------------------------------- */

/* A bounded reader over one payload.  Every get fails with SW_ETRUNC (and
 * stores 0) instead of reading past n; the first failure sticks in err. */
typedef struct sw_rd {
  const uint8_t *p;
  size_t n, off;
  int err;
} sw_rd;

void sw_rd_init(sw_rd *r, const void *p, size_t n);
size_t sw_rd_left(const sw_rd *r);
int sw_rd_get_u8(sw_rd *r, uint8_t *v);
int sw_rd_get_u16(sw_rd *r, uint16_t *v);
int sw_rd_get_u32(sw_rd *r, uint32_t *v);
int sw_rd_get_u64(sw_rd *r, uint64_t *v);
int sw_rd_get_i32(sw_rd *r, int32_t *v);
int sw_rd_get_f32(sw_rd *r, float *v);
int sw_rd_get_f64(sw_rd *r, double *v);
int sw_rd_get_bytes(sw_rd *r, void *out, size_t n);
/* Points at the next n bytes in place; NULL (and SW_ETRUNC) if fewer remain. */
const uint8_t *sw_rd_get_ptr(sw_rd *r, size_t n);

/* ---- Messages ------------------------------------------------------------- */

/* Text fields (worker name, error text) are printable ASCII (0x20..0x7e):
 * they end up in logs, so a peer cannot inject control characters there. */

typedef struct sw_msg_hello {
  uint16_t version;                    /* SW_PROTO_VERSION */
  char name[SW_PROTO_NAME_MAX + 1];    /* 1..64 printable bytes */
  uint16_t cores, threads;             /* >= 1 */
  double slow;                         /* test slow-down factor, in [1, 1000] */
  uint8_t nonce[SW_PROTO_NONCE_SIZE];  /* the worker's (connector's) nonce */
} sw_msg_hello;

typedef struct sw_msg_challenge {
  uint8_t nonce[SW_PROTO_NONCE_SIZE];
} sw_msg_challenge;

/* AUTH (the worker's proof) and AUTH_OK (the coordinator's, sent only after
 * the worker's has verified): sw_auth_proof over (HELLO's nonce,
 * CHALLENGE's nonce) in the sender's role (sw_auth.h). */
typedef struct sw_msg_auth {
  uint8_t mac[SW_PROTO_MAC_SIZE];
} sw_msg_auth;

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
 * f32 grad * (ncols * 6 * depth) when grad is set.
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
 * for their axis, depth, gradients against shading, and every code against
 * the classifier's qmax (so table lookups stay in bounds). */
int sw_proto_rows_check(const sw_msg_rows *m, const sw_msg_scene *scene,
                        sw_diag *diag);

typedef struct sw_msg_drop_rows {
  int axis;
  uint32_t count;
  uint32_t *index;         /* count, strictly increasing; owned */
} sw_msg_drop_rows;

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

/* A frame to render (the header id is the frame id).  Payload: f64
 * azimuth, f64 elevation, u32 width, u32 height, f64 zoom, u8 axis, u8 mode,
 * u16 0, u32 lo, u32 hi (the layer or row range; 0 for sheared), u32
 * nstrips, (u32 v0, u32 v1) * nstrips; for SW_FRAME_SWAP only, then u32
 * nranks, u32 worker id * nranks. */
typedef struct sw_msg_frame {
  sw_view view;            /* finite angles, 1..65536 pixels, zoom > 0 */
  int axis;                /* principal axis the coordinator factored */
  int mode;                /* sw_frame_mode */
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
 * Payload: u32 v0, v1, width, u8 channels, 3 zero bytes, f64 render_ms,
 * u64 samples, then a zlib stream of width*channels*(v1-v0) f32. */
typedef struct sw_msg_strip {
  uint32_t v0, v1, width;
  int channels;            /* 1..4 */
  double render_ms;        /* >= 0, finite */
  uint64_t samples;
  float *data;             /* width*channels*(v1-v0), rows v0..v1-1, finite;
                              owned when decoded */
} sw_msg_strip;

typedef struct sw_msg_heartbeat {
  double time_ms;          /* sender's clock (sw_now_ms) */
  double echo_ms;          /* last time_ms received from the peer, 0 if none */
} sw_msg_heartbeat;

/* A calibration job: render a phantom view `repeats` times. */
typedef struct sw_msg_calibrate {
  uint32_t phantom_n;      /* 2..1024 */
  uint32_t width, height;  /* 1..4096 */
  uint32_t repeats;        /* 1..1000 */
  double azimuth, elevation;
  int shade;
} sw_msg_calibrate;

typedef struct sw_msg_calibrate_result {
  double ms;               /* >= 0, finite */
  uint64_t samples;
} sw_msg_calibrate_result;

typedef struct sw_msg_error {
  int32_t code;
  char text[SW_PROTO_TEXT_MAX + 1];    /* 0..256 printable bytes */
} sw_msg_error;

/* Peer connections (m1's binary swap).  Every worker listens for the
 * others on the address it reaches the coordinator from; the coordinator
 * tells each worker its own id and where the others listen (the address it
 * sees the worker at, and the port the worker reported).  Payload: u16
 * port, u16 0. */
typedef struct sw_msg_peer_port {
  uint16_t port;           /* 1..65535 */
} sw_msg_peer_port;

typedef struct sw_peer_addr {
  uint32_t id;                          /* the coordinator's worker id */
  uint16_t port;                        /* 1..65535 */
  char host[SW_PROTO_HOST_MAX + 1];     /* 1..64 printable bytes, no blank */
} sw_peer_addr;

/* Payload: u32 self, u32 n, then per peer: u32 id, u16 port, u8 host
 * length, u8 0, the host bytes. */
typedef struct sw_msg_peers {
  uint32_t self;           /* the receiver's own id */
  uint32_t n;              /* 0..SW_PROTO_MAX_PEERS */
  sw_peer_addr *peers;     /* n, ids distinct; owned when decoded */
} sw_msg_peers;

/* Peer handshake, mutual (sw_auth_proof over both nonces, sw_auth.h): the
 * connecting worker sends PEER_HELLO with its id and a fresh nonce; the
 * accepting one answers PEER_CHALLENGE with its id and its own nonce (the
 * same layout, sw_msg_peer_hello); the connecting one sends PEER_AUTH with
 * its proof; only once that has verified does the accepting one send its
 * PEER_AUTH.  Payloads: u32 id, nonce (32); u32 id, mac (32). */
typedef struct sw_msg_peer_hello {
  uint32_t id;
  uint8_t nonce[SW_PROTO_NONCE_SIZE];
} sw_msg_peer_hello;

typedef struct sw_msg_peer_auth {
  uint32_t id;
  uint8_t mac[SW_PROTO_MAC_SIZE];
} sw_msg_peer_auth;

/* Encoders append one complete message to b (nothing on failure).  level is
 * a zlib level (-1 default, 0..9). */
int sw_proto_encode_hello(sw_msgbuf *b, uint32_t id, const sw_msg_hello *m, sw_diag *diag);
int sw_proto_encode_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_challenge *m, sw_diag *diag);
int sw_proto_encode_auth(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag);
int sw_proto_encode_auth_ok(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag);
/* AUTH_FAIL and BYE carry no payload. */
int sw_proto_encode_empty(sw_msgbuf *b, int type, uint32_t id, sw_diag *diag);
int sw_proto_encode_scene(sw_msgbuf *b, uint32_t id, const sw_msg_scene *m, sw_diag *diag);
/* Rows index[0..count) (strictly increasing) of e, with gradients when
 * with_grad is set (every non-empty row must then have them). */
int sw_proto_encode_rows(sw_msgbuf *b, uint32_t id, const sw_encoding *e,
                         const uint32_t *index, size_t count, int with_grad,
                         int level, sw_diag *diag);
int sw_proto_encode_drop_rows(sw_msgbuf *b, uint32_t id, const sw_msg_drop_rows *m, sw_diag *diag);
int sw_proto_encode_frame(sw_msgbuf *b, uint32_t frame_id, const sw_msg_frame *m, sw_diag *diag);
/* m->data holds the strip's rows contiguously (width*channels floats each). */
int sw_proto_encode_strip(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m,
                          int level, sw_diag *diag);
int sw_proto_encode_heartbeat(sw_msgbuf *b, uint32_t id, const sw_msg_heartbeat *m, sw_diag *diag);
int sw_proto_encode_calibrate(sw_msgbuf *b, uint32_t id, const sw_msg_calibrate *m, sw_diag *diag);
int sw_proto_encode_calibrate_result(sw_msgbuf *b, uint32_t id,
                                     const sw_msg_calibrate_result *m, sw_diag *diag);
int sw_proto_encode_error(sw_msgbuf *b, uint32_t id, const sw_msg_error *m, sw_diag *diag);
int sw_proto_encode_peer_port(sw_msgbuf *b, uint32_t id, const sw_msg_peer_port *m,
                              sw_diag *diag);
int sw_proto_encode_peers(sw_msgbuf *b, uint32_t id, const sw_msg_peers *m, sw_diag *diag);
int sw_proto_encode_peer_hello(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                               sw_diag *diag);
int sw_proto_encode_peer_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                                   sw_diag *diag);
int sw_proto_encode_peer_auth(sw_msgbuf *b, uint32_t id, const sw_msg_peer_auth *m,
                              sw_diag *diag);

/* Decoders read exactly one payload of n bytes (trailing bytes are an error)
 * and fill *out; on failure *out holds nothing to free. */
int sw_proto_decode_hello(sw_msg_hello *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_challenge(sw_msg_challenge *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_auth(sw_msg_auth *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_scene(sw_msg_scene *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_rows(sw_msg_rows *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_drop_rows(sw_msg_drop_rows *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_frame(sw_msg_frame *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_strip(sw_msg_strip *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_heartbeat(sw_msg_heartbeat *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_calibrate(sw_msg_calibrate *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_calibrate_result(sw_msg_calibrate_result *out, const uint8_t *p,
                                     size_t n, sw_diag *diag);
int sw_proto_decode_error(sw_msg_error *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_peer_port(sw_msg_peer_port *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_peers(sw_msg_peers *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_peer_hello(sw_msg_peer_hello *out, const uint8_t *p, size_t n,
                               sw_diag *diag);
int sw_proto_decode_peer_auth(sw_msg_peer_auth *out, const uint8_t *p, size_t n, sw_diag *diag);

void sw_proto_scene_free(sw_msg_scene *m);           /* accept zeroed structs */
void sw_proto_rows_free(sw_msg_rows *m);
void sw_proto_drop_rows_free(sw_msg_drop_rows *m);
void sw_proto_frame_free(sw_msg_frame *m);
void sw_proto_strip_free(sw_msg_strip *m);
void sw_proto_peers_free(sw_msg_peers *m);

/* Any message, decoded by its header's type. */
typedef struct sw_msg {
  sw_msg_header h;
  union {
    sw_msg_hello hello;
    sw_msg_challenge challenge;
    sw_msg_auth auth;             /* AUTH and AUTH_OK */
    sw_msg_scene scene;
    sw_msg_rows rows;
    sw_msg_drop_rows drop_rows;
    sw_msg_frame frame;
    sw_msg_strip strip;
    sw_msg_heartbeat heartbeat;
    sw_msg_calibrate calibrate;
    sw_msg_calibrate_result calibrate_result;
    sw_msg_error error;
    sw_msg_peer_port peer_port;
    sw_msg_peers peers;
    sw_msg_peer_hello peer_hello; /* PEER_HELLO and PEER_CHALLENGE */
    sw_msg_peer_auth peer_auth;
  } u;
} sw_msg;

/* Decodes payload p (h->length bytes) by h->type, which must be valid
 * (sw_wire_parse_header). */
int sw_proto_decode(sw_msg *out, const sw_msg_header *h, const uint8_t *p, sw_diag *diag);
void sw_proto_msg_free(sw_msg *m);   /* accepts a zeroed message */

/* ---- Connection state ----------------------------------------------------- */

/* The order of a conversation, the same on both ends:
 *   HELLO (W) -> CHALLENGE (C) -> AUTH (W) -> AUTH_OK or AUTH_FAIL (C)
 * (the worker checks AUTH_OK's proof and closes when it is wrong),
 * then, authenticated: SCENE, ROWS, DROP_ROWS, FRAME, CALIBRATE, PEERS from
 * the coordinator, STRIP, CALIBRATE_RESULT, PEER_PORT from the worker,
 * HEARTBEAT both ways.  ERROR and BYE are legal at any time; BYE, AUTH_FAIL and an ERROR
 * before authentication end the conversation.  ROWS, DROP_ROWS and FRAME
 * need a SCENE first, STRIP a FRAME first, CALIBRATE_RESULT an outstanding
 * CALIBRATE. */
typedef enum {
  SW_ROLE_COORDINATOR = 1,
  SW_ROLE_WORKER = 2,
  /* A worker-to-worker connection (m1's binary swap), each end's role:
   *   PEER_HELLO (connector) -> PEER_CHALLENGE (acceptor) -> PEER_AUTH
   *   (connector) -> PEER_AUTH (acceptor),
   * then STRIP (the halves of each round) and HEARTBEAT both ways; ERROR
   * and BYE at any time, ERROR before the handshake ends ending it.  No
   * coordinator message is legal here, and no peer message on a
   * coordinator connection. */
  SW_ROLE_PEER_CONNECT = 3,
  SW_ROLE_PEER_ACCEPT = 4
} sw_proto_role;

typedef enum {
  SW_PS_HELLO = 0,   /* next: HELLO */
  SW_PS_CHALLENGE,   /* next: CHALLENGE */
  SW_PS_AUTH,        /* next: AUTH */
  SW_PS_VERDICT,     /* next: AUTH_OK or AUTH_FAIL */
  SW_PS_READY,       /* authenticated */
  SW_PS_CLOSED       /* nothing more */
} sw_proto_state;

typedef struct sw_proto_conn {
  sw_proto_role role;      /* this end */
  sw_proto_state state;
  int have_scene;
  uint32_t frames;         /* FRAMEs seen (saturating) */
  uint32_t calibrations;   /* CALIBRATEs without a result yet */
} sw_proto_conn;

void sw_proto_conn_init(sw_proto_conn *c, sw_proto_role role);
/* A message of this type arrived from the peer: 0 and the state advances, or
 * SW_EPROTO with the reason in diag (the transport closes the connection). */
int sw_proto_conn_expect(sw_proto_conn *c, int type, sw_diag *diag);
/* This end is about to send a type: the same check from the other side. */
int sw_proto_conn_sending(sw_proto_conn *c, int type, sw_diag *diag);
/* sw_proto_conn_sending for every complete message in b, in order (a transport
 * about to write b); stops at the first that may not go. */
int sw_proto_conn_sending_all(sw_proto_conn *c, const sw_msgbuf *b, sw_diag *diag);
/* True once authenticated (and not closed). */
int sw_proto_conn_authenticated(const sw_proto_conn *c);

/* ---- Stream decoding ------------------------------------------------------ */

/* Reassembles messages from bytes in arbitrary chunks (a read callback may
 * deliver one byte or many messages).  The header is checked as soon as its
 * 16 bytes are in, against the type's maximum and the connection's cap, and
 * (when conn is set) against the connection state through sw_proto_conn_expect,
 * so an oversized, unauthenticated or out-of-order message is refused before
 * its payload is buffered.  The payload buffer grows with the bytes that
 * actually arrive, not with the declared length. */
typedef struct sw_proto_stream {
  size_t cap;              /* largest payload this connection accepts; 0: the type table's */
  sw_proto_conn *conn;     /* optional; the stream then calls sw_proto_conn_expect itself */
  uint8_t hbuf[SW_PROTO_HEADER_SIZE];
  size_t hn;
  int have_header, ready;
  sw_msg_header hdr;
  uint8_t *buf;
  size_t bn, bcap;
  int err;                 /* sticky: a failed stream stays failed */
} sw_proto_stream;

/* cap 0 leaves only the per-type maximum; conn may be NULL.  When conn is
 * set, every accepted header has already advanced it (do not call
 * sw_proto_conn_expect again for received messages). */
void sw_proto_stream_init(sw_proto_stream *s, size_t cap, sw_proto_conn *conn);
void sw_proto_stream_destroy(sw_proto_stream *s);
/* Consumes bytes from data[0..n) and stores how many in *used; stops after
 * one complete message.  Returns 1 when a message is ready (s->hdr and
 * s->buf, valid until the next feed), 0 when every byte was used without
 * completing one, or a negative error (which every later call returns). */
int sw_proto_stream_feed(sw_proto_stream *s, const void *data, size_t n,
                         size_t *used, sw_diag *diag);
/* Takes ownership of the ready message's payload (free() it); NULL for an
 * empty payload. */
uint8_t *sw_proto_stream_take(sw_proto_stream *s);
/* Decodes the ready message into *out and frees its wire bytes (a decoded
 * message owns its data, so they need not stay in the stream's buffer).
 * On failure *out holds nothing to free. */
int sw_proto_stream_decode(sw_proto_stream *s, sw_msg *out, sw_diag *diag);

#endif
