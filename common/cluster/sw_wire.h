/* sw_wire.h: what every message shares: its 16-byte header, the message
 * types, who may send each and how large its payload may be (wire.c).
 *
 * A message is a 16-byte header and a payload, every field little-endian:
 *
 *   u32 magic 'SWP1' (0x31505753)  u16 version (SW_PROTO_VERSION)  u16 type
 *   u32 length (payload bytes)     u32 id (request id; the frame id for FRAME and STRIP)
 *
 * The type table is the one place that bounds a payload by its type: the
 * writer (sw_msgbuf_finish) and the header check below both read it, and
 * the state machine (sw_proto_conn.h) reads who may send a type.  Nothing
 * here allocates.
 */
#ifndef SW_WIRE_H
#define SW_WIRE_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"

#define SW_PROTO_MAGIC 0x31505753u   /* "SWP1" read as a little-endian u32 */
#define SW_PROTO_VERSION 7          /* 7: STRIP and BAND run-coded bodies;
                                      6: FRAME flag RAW, STRIP and BAND raw bodies;
                                      5: FRAME flag STORED (the strips' level by the link);
                                      4: FRAME flags, BAND (workers warp their bands);
                                      3: STRIP carries CPU time and quota; 2: mutual proofs */
/* Not a zlib level: a STRIP's or BAND's body raw, no zlib stream
 * (protocol 6, on a link faster than any compressor, where zlib's stored
 * blocks cost their copies and an adler32 of every byte; sw_zbody.h). */
#define SW_PROTO_LEVEL_RAW (-2)
/* Nor this: a STRIP's or BAND's body run-coded (protocol 7,
 * SW_STRIP_BODY_RUNS: raw floats with the transparent pixels left out; raw
 * instead when that would be larger). */
#define SW_PROTO_LEVEL_RUNS (-3)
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
#define SW_PROTO_PEER_ENTRY 8u       /* PEERS entry bytes before the host */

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
  SW_MSG_BAND,             /* W -> C: a sheared strip warped into its band of the final image */
  SW_MSG_LAST
} sw_msg_type;

/* Who may send a type (bit mask): on a coordinator connection the worker
 * or the coordinator, on a peer connection the worker that connected or the
 * one that accepted. */
#define SW_PROTO_FROM_WORKER 1
#define SW_PROTO_FROM_COORDINATOR 2
#define SW_PROTO_FROM_CONNECTOR 4
#define SW_PROTO_FROM_ACCEPTOR 8

/* 1 when type is in (SW_MSG_UNKNOWN, SW_MSG_LAST). */
int sw_wire_type_ok(int type);

/* "HELLO", ...; "UNKNOWN" for a value out of range. */
const char *sw_wire_type_name(int type);
/* Largest and smallest payload a type may declare; 0 for an invalid type. */
uint32_t sw_wire_max_payload(int type);
uint32_t sw_wire_min_payload(int type);
/* SW_PROTO_FROM_WORKER and _COORDINATOR bits of a type (a peer message
 * counts as the worker's); 0 for an invalid type. */
int sw_wire_direction(int type);
/* Every SW_PROTO_FROM_* bit of a type, the peer ones included (for the
 * connection state machine, sw_proto_conn.h); 0 for an invalid type. */
int sw_wire_senders(int type);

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

#endif
