/* proto_conn.c: the connection state machine (sw_proto_conn.h): which
 * message may come next on a coordinator-worker or a peer connection, from
 * either end. */
#include "sw_proto_conn.h"

#include <string.h>

#include "sw_wire.h"

#define CW_DIRS (SW_PROTO_FROM_WORKER | SW_PROTO_FROM_COORDINATOR)
#define PEER_DIRS (SW_PROTO_FROM_CONNECTOR | SW_PROTO_FROM_ACCEPTOR)

void
sw_proto_conn_init(sw_proto_conn *c, sw_proto_role role)
{
  memset(c, 0, sizeof *c);
  c->role = role;
  c->state = SW_PS_HELLO;
}

int
sw_proto_conn_authenticated(const sw_proto_conn *c)
{
  return c->state == SW_PS_READY;
}

static const char *const sw__state_next[] = {
  [SW_PS_HELLO] = "HELLO", [SW_PS_CHALLENGE] = "CHALLENGE", [SW_PS_AUTH] = "AUTH",
  [SW_PS_VERDICT] = "AUTH_OK or AUTH_FAIL", [SW_PS_READY] = "an authenticated message",
  [SW_PS_CLOSED] = "nothing",
};

/* Who a sender bit is, for messages. */
static const char *
sw__who(int from)
{
  switch (from) {
  case SW_PROTO_FROM_WORKER: return "worker";
  case SW_PROTO_FROM_COORDINATOR: return "coordinator";
  case SW_PROTO_FROM_CONNECTOR: return "connecting peer";
  default: return "accepting peer";
  }
}

/* What every conversation checks first: a known type, legal on this kind of
 * connection from this sender, before the conversation ended; then BYE ends
 * it, and an ERROR ends it unless authenticated (after that, an ERROR is a
 * report the transport logs).  1 when the message is handled here, 0 when
 * the state machine of its kind of connection takes it, or SW_EPROTO. */
static int
sw__step_common(sw_proto_conn *c, int type, int from, sw_diag *diag)
{
  const int kind = from & PEER_DIRS ? PEER_DIRS : CW_DIRS;
  const char *who = sw__who(from);
  if (!sw_wire_type_ok(type))
    return sw_diag_set(diag, SW_EPROTO, "proto: message type %d from the %s", type, who);
  const char *name = sw_wire_type_name(type);
  int dir = sw_wire_senders(type) & kind;
  if (dir == 0)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s on a %s connection", name,
                       kind == PEER_DIRS ? "peer" : "coordinator");
  if (!(dir & from))
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s (only the %s sends it)", name,
                       who, sw__who(kind & ~from));
  if (c->state == SW_PS_CLOSED)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s after the conversation ended", name);
  if (type == SW_MSG_BYE) {
    c->state = SW_PS_CLOSED;
    return 1;
  }
  if (type == SW_MSG_ERROR) {
    if (c->state != SW_PS_READY)
      c->state = SW_PS_CLOSED;
    return 1;
  }
  return 0;
}

/* One step of a peer conversation (SW_ROLE_PEER_*); `from` is the sender's
 * SW_PROTO_FROM_CONNECTOR or SW_PROTO_FROM_ACCEPTOR bit.
 * The handshake reuses the first states: SW_PS_HELLO waits for PEER_HELLO
 * from the connector, SW_PS_CHALLENGE for PEER_CHALLENGE from the acceptor,
 * SW_PS_AUTH for PEER_AUTH from the connector, SW_PS_VERDICT for PEER_AUTH
 * from the acceptor (so the acceptor cannot send its proof before the
 * connector's); then SW_PS_READY (STRIP and HEARTBEAT both ways, a STRIP
 * needing no FRAME here) until BYE.  An ERROR before READY ends it. */
static int
sw__peer_step(sw_proto_conn *c, int type, int from, sw_diag *diag)
{
  int done = sw__step_common(c, type, from, diag);
  if (done != 0)
    return done < 0 ? done : 0;
  const char *who = sw__who(from), *name = sw_wire_type_name(type);
  static const struct { int type, from; const char *what; } next_of[] = {
    [SW_PS_HELLO] = { SW_MSG_PEER_HELLO, SW_PROTO_FROM_CONNECTOR,
                      "PEER_HELLO from the connecting peer" },
    [SW_PS_CHALLENGE] = { SW_MSG_PEER_CHALLENGE, SW_PROTO_FROM_ACCEPTOR,
                          "PEER_CHALLENGE from the accepting peer" },
    [SW_PS_AUTH] = { SW_MSG_PEER_AUTH, SW_PROTO_FROM_CONNECTOR,
                     "PEER_AUTH from the connecting peer" },
    [SW_PS_VERDICT] = { SW_MSG_PEER_AUTH, SW_PROTO_FROM_ACCEPTOR,
                        "PEER_AUTH from the accepting peer" },
  };
  switch (c->state) {
  case SW_PS_HELLO:
  case SW_PS_CHALLENGE:
  case SW_PS_AUTH:
  case SW_PS_VERDICT:
    if (type == next_of[c->state].type && from == next_of[c->state].from) {
      c->state = (sw_proto_state)(c->state + 1);
      return 0;
    }
    if (type == SW_MSG_STRIP || type == SW_MSG_HEARTBEAT)
      return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s before authentication",
                         name, who);
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s out of order (expected %s)",
                       name, who, next_of[c->state].what);
  case SW_PS_READY:
    if (type == SW_MSG_STRIP || type == SW_MSG_HEARTBEAT)
      return 0;
    return sw_diag_set(diag, SW_EPROTO, "proto: %s after the peer handshake", name);
  case SW_PS_CLOSED:
    break;
  }
  return sw_diag_set(diag, SW_EPROTO, "proto: %s in peer state %d", name, (int)c->state);
}

/* One step of the conversation; `from` is the sender's SW_PROTO_FROM_* bit. */
static int
sw__conn_step(sw_proto_conn *c, int type, int from, sw_diag *diag)
{
  if (from & PEER_DIRS)
    return sw__peer_step(c, type, from, diag);
  int done = sw__step_common(c, type, from, diag);
  if (done != 0)
    return done < 0 ? done : 0;
  const char *who = sw__who(from), *name = sw_wire_type_name(type);
  static const int next_of[] = { [SW_PS_HELLO] = SW_MSG_HELLO,
                                 [SW_PS_CHALLENGE] = SW_MSG_CHALLENGE,
                                 [SW_PS_AUTH] = SW_MSG_AUTH };
  switch (c->state) {
  case SW_PS_HELLO:
  case SW_PS_CHALLENGE:
  case SW_PS_AUTH:
    if (type != next_of[c->state])
      break;
    c->state = (sw_proto_state)(c->state + 1);
    return 0;
  case SW_PS_VERDICT:
    if (type == SW_MSG_AUTH_OK) {
      c->state = SW_PS_READY;
      return 0;
    }
    if (type == SW_MSG_AUTH_FAIL) {
      c->state = SW_PS_CLOSED;
      return 0;
    }
    break;
  case SW_PS_READY:
    switch ((sw_msg_type)type) {
    case SW_MSG_SCENE: c->have_scene = 1; return 0;
    case SW_MSG_ROWS:
    case SW_MSG_DROP_ROWS:
    case SW_MSG_FRAME:
      if (!c->have_scene)
        return sw_diag_set(diag, SW_EPROTO, "proto: %s before SCENE", name);
      if (type == SW_MSG_FRAME && c->frames < UINT32_MAX)
        c->frames++;
      return 0;
    case SW_MSG_STRIP:
    case SW_MSG_BAND:
      if (c->frames == 0)
        return sw_diag_set(diag, SW_EPROTO, "proto: %s before any FRAME", name);
      return 0;
    case SW_MSG_HEARTBEAT: return 0;
    case SW_MSG_CALIBRATE:
      if (c->calibrations == UINT32_MAX)
        return sw_diag_set(diag, SW_EPROTO, "proto: too many CALIBRATE outstanding");
      c->calibrations++;
      return 0;
    case SW_MSG_CALIBRATE_RESULT:
      if (c->calibrations == 0)
        return sw_diag_set(diag, SW_EPROTO, "proto: CALIBRATE_RESULT without a CALIBRATE");
      c->calibrations--;
      return 0;
    case SW_MSG_PEER_PORT:
    case SW_MSG_PEERS: return 0;
    default:
      return sw_diag_set(diag, SW_EPROTO, "proto: %s after authentication", name);
    }
  case SW_PS_CLOSED:
    break;
  }
  if (c->state != SW_PS_READY && type > SW_MSG_AUTH_FAIL)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s before authentication", name,
                       who);
  return sw_diag_set(diag, SW_EPROTO, "proto: %s out of order (expected %s)", name,
                     sw__state_next[c->state]);
}

/* The sender's bit for a message from this end (remote 0) or the other. */
static int
sw__sender(const sw_proto_conn *c, int remote)
{
  switch (c->role) {
  case SW_ROLE_COORDINATOR: return remote ? SW_PROTO_FROM_WORKER : SW_PROTO_FROM_COORDINATOR;
  case SW_ROLE_PEER_CONNECT: return remote ? SW_PROTO_FROM_ACCEPTOR : SW_PROTO_FROM_CONNECTOR;
  case SW_ROLE_PEER_ACCEPT: return remote ? SW_PROTO_FROM_CONNECTOR : SW_PROTO_FROM_ACCEPTOR;
  default: return remote ? SW_PROTO_FROM_COORDINATOR : SW_PROTO_FROM_WORKER;
  }
}

int
sw_proto_conn_expect(sw_proto_conn *c, int type, sw_diag *diag)
{
  return sw__conn_step(c, type, sw__sender(c, 1), diag);
}

int
sw_proto_conn_sending(sw_proto_conn *c, int type, sw_diag *diag)
{
  return sw__conn_step(c, type, sw__sender(c, 0), diag);
}

int
sw_proto_conn_sending_all(sw_proto_conn *c, const sw_msgbuf *b, sw_diag *diag)
{
  size_t off = 0;
  while (off + SW_PROTO_HEADER_SIZE <= b->n) {
    sw_msg_header h;
    int err = sw_wire_parse_header(b->p + off, &h, diag);
    if (!err)
      err = sw_proto_conn_sending(c, h.type, diag);
    if (err)
      return err;
    off += SW_PROTO_HEADER_SIZE + (size_t)h.length;
  }
  return 0;
}
