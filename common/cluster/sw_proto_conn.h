/* sw_proto_conn.h: the connection state machine (proto_conn.c): which
 * message may come next on a connection, checked for what arrives
 * (sw_proto_conn_expect) and for what this end sends (sw_proto_conn_sending).
 *
 * A sw_proto_conn is a small value the transport owns, one per connection;
 * it allocates nothing.  The stream decoder (sw_proto_stream.h) can call
 * sw_proto_conn_expect itself for every header it accepts.
 */
#ifndef SW_PROTO_CONN_H
#define SW_PROTO_CONN_H

#include <stdint.h>

#include "sw_error.h"
#include "sw_msgbuf.h"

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

#endif
