/* sw_proto.h: the cluster wire protocol, independent of any transport.
 *
 * This header offers the conversation's small messages (proto.c: the
 * handshake, HEARTBEAT, CALIBRATE and its result, ERROR, and the peer
 * messages of m1's binary swap) and decoding any message by its header
 * (sw_proto_decode), and includes the rest of the protocol, one header per
 * job, so that a transport needs only this one:
 *
 *   sw_wire.h          the header, the message types, who sends each, bounds
 *   sw_msgbuf.h        the writer: a growable buffer of complete messages
 *   sw_rd.h            the reader: bounded little-endian reads of a payload
 *   sw_proto_scene.h   SCENE, ROWS, DROP_ROWS
 *   sw_proto_frame.h   FRAME, STRIP
 *   sw_proto_conn.h    the connection state machine
 *   sw_proto_stream.h  the incremental stream decoder
 *
 * (sw_le.h and sw_zbody.h, the byte order and the zlib bodies, are the
 * codecs' own.)  Nothing here touches a socket: the transport feeds bytes in
 * and writes the buffers out.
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

#include "sw_error.h"
#include "sw_msgbuf.h"
#include "sw_proto_conn.h"
#include "sw_proto_frame.h"
#include "sw_proto_scene.h"
#include "sw_proto_stream.h"
#include "sw_rd.h"
#include "sw_wire.h"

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
 * a zlib level (-1 default, 0..9).  Decoders read exactly one payload of n
 * bytes (trailing bytes are an error) and fill *out; on failure *out holds
 * nothing to free.  The frees accept zeroed structs. */
int sw_proto_encode_hello(sw_msgbuf *b, uint32_t id, const sw_msg_hello *m, sw_diag *diag);
int sw_proto_encode_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_challenge *m, sw_diag *diag);
int sw_proto_encode_auth(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag);
int sw_proto_encode_auth_ok(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag);
/* AUTH_FAIL and BYE carry no payload. */
int sw_proto_encode_empty(sw_msgbuf *b, int type, uint32_t id, sw_diag *diag);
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

int sw_proto_decode_hello(sw_msg_hello *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_challenge(sw_msg_challenge *out, const uint8_t *p, size_t n, sw_diag *diag);
int sw_proto_decode_auth(sw_msg_auth *out, const uint8_t *p, size_t n, sw_diag *diag);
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
    sw_msg_band band;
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

#endif
