/* proto.c: the conversation's small messages (sw_proto.h): the handshake
 * (HELLO, CHALLENGE, AUTH, AUTH_OK, AUTH_FAIL, BYE), HEARTBEAT, CALIBRATE and
 * its result, ERROR, the peer messages (PEER_PORT, PEERS, PEER_HELLO,
 * PEER_CHALLENGE, PEER_AUTH), and decoding any message by its header.  The
 * data messages are proto_scene.c (SCENE, ROWS, DROP_ROWS) and proto_frame.c
 * (FRAME, STRIP). */
#include "sw_proto.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Printable ASCII only: names and error texts go to logs. */
static int
sw__text_ok(const uint8_t *p, size_t n)
{
  for (size_t i = 0; i < n; i++)
    if (p[i] < 0x20 || p[i] > 0x7e)
      return 0;
  return 1;
}

/* ---- HELLO, CHALLENGE, AUTH, empty ------------------------------------------ */

int
sw_proto_encode_hello(sw_msgbuf *b, uint32_t id, const sw_msg_hello *m, sw_diag *diag)
{
  size_t len = strnlen(m->name, sizeof m->name);
  if (len == 0 || len > SW_PROTO_NAME_MAX || !sw__text_ok((const uint8_t *)m->name, len))
    return sw_diag_set(diag, SW_EINVAL, "proto: HELLO name must be 1..%d printable bytes",
                       SW_PROTO_NAME_MAX);
  int err = sw_msgbuf_begin(b, SW_MSG_HELLO, id);
  if (err)
    return sw_diag_set(diag, err, "proto: HELLO: %s", sw_strerror(err));
  sw_msgbuf_put_u16(b, m->version);
  sw_msgbuf_put_u8(b, (uint8_t)len);
  sw_msgbuf_put_bytes(b, m->name, len);
  sw_msgbuf_put_u16(b, m->cores);
  sw_msgbuf_put_u16(b, m->threads);
  sw_msgbuf_put_f64(b, m->slow);
  sw_msgbuf_put_bytes(b, m->nonce, sizeof m->nonce);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_hello(sw_msg_hello *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t len = 0;
  sw_rd_get_u16(&r, &out->version);
  sw_rd_get_u8(&r, &len);
  if (!r.err && (len == 0 || len > SW_PROTO_NAME_MAX))
    return sw_diag_set(diag, SW_EPARSE, "proto: HELLO name of %u bytes (1..%d)",
                       (unsigned)len, SW_PROTO_NAME_MAX);
  const uint8_t *name = sw_rd_get_ptr(&r, len);
  sw_rd_get_u16(&r, &out->cores);
  sw_rd_get_u16(&r, &out->threads);
  sw_rd_get_f64(&r, &out->slow);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  int err = sw_rd_end(&r, "HELLO", diag);
  if (err)
    return err;
  if (!sw__text_ok(name, len))
    return sw_diag_set(diag, SW_EPARSE, "proto: HELLO name has non-printable bytes");
  memcpy(out->name, name, len);
  out->name[len] = '\0';
  if (out->version != SW_PROTO_VERSION)
    return sw_diag_set(diag, SW_EPROTO, "proto: HELLO from protocol version %u",
                       (unsigned)out->version);
  if (out->cores == 0 || out->threads == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: HELLO with %u cores, %u threads",
                       (unsigned)out->cores, (unsigned)out->threads);
  if (!(out->slow >= 1.0 && out->slow <= 1000.0))
    return sw_diag_set(diag, SW_ERANGE, "proto: HELLO slow factor %g outside [1, 1000]",
                       out->slow);
  return 0;
}

static int
sw__encode_fixed(sw_msgbuf *b, int type, uint32_t id, const void *p, size_t n,
                 sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, type, id);
  if (err)
    return sw_diag_set(diag, err, "proto: %s: %s", sw_wire_type_name(type), sw_strerror(err));
  sw_msgbuf_put_bytes(b, p, n);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_encode_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_challenge *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_CHALLENGE, id, m->nonce, sizeof m->nonce, diag);
}

int
sw_proto_encode_auth(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_AUTH, id, m->mac, sizeof m->mac, diag);
}

int
sw_proto_encode_auth_ok(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_AUTH_OK, id, m->mac, sizeof m->mac, diag);
}

int
sw_proto_encode_empty(sw_msgbuf *b, int type, uint32_t id, sw_diag *diag)
{
  if (type != SW_MSG_AUTH_FAIL && type != SW_MSG_BYE)
    return sw_diag_set(diag, SW_EINVAL, "proto: %s is not an empty message",
                       sw_wire_type_name(type));
  return sw__encode_fixed(b, type, id, NULL, 0, diag);
}

int
sw_proto_decode_challenge(sw_msg_challenge *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  return sw_rd_end(&r, "CHALLENGE", diag);
}

int
sw_proto_decode_auth(sw_msg_auth *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_bytes(&r, out->mac, sizeof out->mac);
  return sw_rd_end(&r, "AUTH", diag);
}

/* ---- HEARTBEAT, CALIBRATE, CALIBRATE_RESULT, ERROR -------------------------- */

int
sw_proto_encode_heartbeat(sw_msgbuf *b, uint32_t id, const sw_msg_heartbeat *m, sw_diag *diag)
{
  if (!isfinite(m->time_ms) || !isfinite(m->echo_ms))
    return sw_diag_set(diag, SW_EINVAL, "proto: HEARTBEAT times must be finite");
  int err = sw_msgbuf_begin(b, SW_MSG_HEARTBEAT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: HEARTBEAT: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->time_ms);
  sw_msgbuf_put_f64(b, m->echo_ms);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_heartbeat(sw_msg_heartbeat *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_f64(&r, &out->time_ms);
  sw_rd_get_f64(&r, &out->echo_ms);
  int err = sw_rd_end(&r, "HEARTBEAT", diag);
  if (!err && (!isfinite(out->time_ms) || !isfinite(out->echo_ms)))
    err = sw_diag_set(diag, SW_ERANGE, "proto: HEARTBEAT times are not finite");
  return err;
}

static int
sw__calibrate_check(const sw_msg_calibrate *m, sw_diag *diag)
{
  if (m->phantom_n < 2 || m->phantom_n > 1024 || m->width < 1 || m->width > 4096 ||
      m->height < 1 || m->height > 4096 || m->repeats < 1 || m->repeats > 1000 ||
      !isfinite(m->azimuth) || !isfinite(m->elevation) || (m->shade != 0 && m->shade != 1))
    return sw_diag_set(diag, SW_ERANGE,
                       "proto: CALIBRATE phantom %lu, %lux%lu, %lu repeats, angles %g %g, "
                       "shade %d",
                       (unsigned long)m->phantom_n, (unsigned long)m->width,
                       (unsigned long)m->height, (unsigned long)m->repeats, m->azimuth,
                       m->elevation, m->shade);
  return 0;
}

int
sw_proto_encode_calibrate(sw_msgbuf *b, uint32_t id, const sw_msg_calibrate *m, sw_diag *diag)
{
  int err = sw__calibrate_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_CALIBRATE, id);
  if (err)
    return sw_diag_set(diag, err, "proto: CALIBRATE: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->phantom_n);
  sw_msgbuf_put_u32(b, m->width);
  sw_msgbuf_put_u32(b, m->height);
  sw_msgbuf_put_u32(b, m->repeats);
  sw_msgbuf_put_f64(b, m->azimuth);
  sw_msgbuf_put_f64(b, m->elevation);
  sw_msgbuf_put_u8(b, (uint8_t)m->shade);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_calibrate(sw_msg_calibrate *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t shade, z8;
  uint16_t z16;
  sw_rd_get_u32(&r, &out->phantom_n);
  sw_rd_get_u32(&r, &out->width);
  sw_rd_get_u32(&r, &out->height);
  sw_rd_get_u32(&r, &out->repeats);
  sw_rd_get_f64(&r, &out->azimuth);
  sw_rd_get_f64(&r, &out->elevation);
  sw_rd_get_u8(&r, &shade);
  sw_rd_get_u8(&r, &z8);
  sw_rd_get_u16(&r, &z16);
  int err = sw_rd_end(&r, "CALIBRATE", diag);
  if (err)
    return err;
  if (z8 || z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: CALIBRATE padding is not zero");
  out->shade = shade;
  return sw__calibrate_check(out, diag);
}

int
sw_proto_encode_calibrate_result(sw_msgbuf *b, uint32_t id, const sw_msg_calibrate_result *m,
                                 sw_diag *diag)
{
  if (!(isfinite(m->ms) && m->ms >= 0))
    return sw_diag_set(diag, SW_EINVAL, "proto: CALIBRATE_RESULT time %g", m->ms);
  int err = sw_msgbuf_begin(b, SW_MSG_CALIBRATE_RESULT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: CALIBRATE_RESULT: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->ms);
  sw_msgbuf_put_u64(b, m->samples);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_calibrate_result(sw_msg_calibrate_result *out, const uint8_t *p, size_t n,
                                 sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_f64(&r, &out->ms);
  sw_rd_get_u64(&r, &out->samples);
  int err = sw_rd_end(&r, "CALIBRATE_RESULT", diag);
  if (!err && !(isfinite(out->ms) && out->ms >= 0))
    err = sw_diag_set(diag, SW_ERANGE, "proto: CALIBRATE_RESULT time %g", out->ms);
  return err;
}

int
sw_proto_encode_error(sw_msgbuf *b, uint32_t id, const sw_msg_error *m, sw_diag *diag)
{
  size_t len = strnlen(m->text, sizeof m->text);
  if (len > SW_PROTO_TEXT_MAX || !sw__text_ok((const uint8_t *)m->text, len))
    return sw_diag_set(diag, SW_EINVAL, "proto: ERROR text must be 0..%d printable bytes",
                       SW_PROTO_TEXT_MAX);
  int err = sw_msgbuf_begin(b, SW_MSG_ERROR, id);
  if (err)
    return sw_diag_set(diag, err, "proto: ERROR: %s", sw_strerror(err));
  sw_msgbuf_put_i32(b, m->code);
  sw_msgbuf_put_u16(b, (uint16_t)len);
  sw_msgbuf_put_bytes(b, m->text, len);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_error(sw_msg_error *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint16_t len;
  sw_rd_get_i32(&r, &out->code);
  sw_rd_get_u16(&r, &len);
  if (!r.err && len > SW_PROTO_TEXT_MAX)
    return sw_diag_set(diag, SW_EPARSE, "proto: ERROR text of %u bytes (at most %d)",
                       (unsigned)len, SW_PROTO_TEXT_MAX);
  const uint8_t *text = sw_rd_get_ptr(&r, len);
  int err = sw_rd_end(&r, "ERROR", diag);
  if (err)
    return err;
  if (!sw__text_ok(text, len))
    return sw_diag_set(diag, SW_EPARSE, "proto: ERROR text has non-printable bytes");
  if (len)
    memcpy(out->text, text, len);
  out->text[len] = '\0';
  return 0;
}

/* ---- PEER_PORT, PEERS, PEER_HELLO, PEER_AUTH -------------------------------- */

int
sw_proto_encode_peer_port(sw_msgbuf *b, uint32_t id, const sw_msg_peer_port *m,
                          sw_diag *diag)
{
  if (m->port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEER_PORT port 0");
  int err = sw_msgbuf_begin(b, SW_MSG_PEER_PORT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEER_PORT: %s", sw_strerror(err));
  sw_msgbuf_put_u16(b, m->port);
  sw_msgbuf_put_u16(b, 0);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_peer_port(sw_msg_peer_port *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint16_t z16;
  sw_rd_get_u16(&r, &out->port);
  sw_rd_get_u16(&r, &z16);
  int err = sw_rd_end(&r, "PEER_PORT", diag);
  if (err)
    return err;
  if (z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: PEER_PORT padding is not zero");
  if (out->port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEER_PORT port 0");
  return 0;
}

/* Peer i of a PEERS list, with its host's len bytes h (not yet copied into
 * it): a numeric address (printable, no blank), a port, an id not among
 * peers[0..i).  Shared by the encoder and the decoder. */
static int
sw__peer_check(const sw_peer_addr *peers, uint32_t i, const uint8_t *h, size_t len,
               sw_diag *diag)
{
  if (len < 1 || len > SW_PROTO_HOST_MAX)
    return sw_diag_set(diag, SW_EPARSE, "proto: PEERS host %lu of %zu bytes (1..%d)",
                       (unsigned long)i, len, SW_PROTO_HOST_MAX);
  for (size_t k = 0; k < len; k++)
    if (h[k] < 0x21 || h[k] > 0x7e)
      return sw_diag_set(diag, SW_EPARSE, "proto: PEERS host %lu has a blank or non-printable "
                         "byte", (unsigned long)i);
  if (peers[i].port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS peer %lu has port 0", (unsigned long)i);
  for (uint32_t k = 0; k < i; k++)
    if (peers[k].id == peers[i].id)
      return sw_diag_set(diag, SW_EPARSE, "proto: PEERS lists worker %lu twice",
                         (unsigned long)peers[i].id);
  return 0;
}

int
sw_proto_encode_peers(sw_msgbuf *b, uint32_t id, const sw_msg_peers *m, sw_diag *diag)
{
  if (m->n > SW_PROTO_MAX_PEERS)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS with %lu peers (at most %d)",
                       (unsigned long)m->n, SW_PROTO_MAX_PEERS);
  if (m->n && m->peers == NULL)
    return sw_diag_set(diag, SW_EINVAL, "proto: PEERS without its list");
  for (uint32_t i = 0; i < m->n; i++) {
    const char *h = m->peers[i].host;
    int err = sw__peer_check(m->peers, i, (const uint8_t *)h,
                             strnlen(h, sizeof m->peers[i].host), diag);
    if (err)
      return err;
  }
  int err = sw_msgbuf_begin(b, SW_MSG_PEERS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEERS: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->self);
  sw_msgbuf_put_u32(b, m->n);
  for (uint32_t i = 0; i < m->n; i++) {
    const sw_peer_addr *a = &m->peers[i];
    size_t len = strlen(a->host);   /* checked above: 1..SW_PROTO_HOST_MAX */
    sw_msgbuf_put_u32(b, a->id);
    sw_msgbuf_put_u16(b, a->port);
    sw_msgbuf_put_u8(b, (uint8_t)len);
    sw_msgbuf_put_u8(b, 0);
    sw_msgbuf_put_bytes(b, a->host, len);
  }
  return sw_msgbuf_finish(b, diag);
}

void
sw_proto_peers_free(sw_msg_peers *m)
{
  free(m->peers);
  m->peers = NULL;
  m->n = 0;
}

int
sw_proto_decode_peers(sw_msg_peers *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint32_t self, count;
  sw_rd_get_u32(&r, &self);
  sw_rd_get_u32(&r, &count);
  if (r.err)
    return sw_rd_end(&r, "PEERS", diag);
  if (count > SW_PROTO_MAX_PEERS)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS with %lu peers (at most %d)",
                       (unsigned long)count, SW_PROTO_MAX_PEERS);
  /* Every entry takes at least its fixed part (and a host byte, which the
   * entry's own check asks for). */
  if (sw_rd_left(&r) / SW_PROTO_PEER_ENTRY < count)
    return sw_diag_set(diag, SW_ETRUNC, "proto: PEERS lists %lu peers in %zu bytes",
                       (unsigned long)count, sw_rd_left(&r));
  out->peers = calloc((size_t)count + 1, sizeof *out->peers);
  if (out->peers == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: PEERS: out of memory");
  out->self = self;
  out->n = count;
  int err = 0;
  for (uint32_t i = 0; i < count; i++) {
    sw_peer_addr *a = &out->peers[i];
    uint8_t len, z8;
    sw_rd_get_u32(&r, &a->id);
    sw_rd_get_u16(&r, &a->port);
    sw_rd_get_u8(&r, &len);
    sw_rd_get_u8(&r, &z8);
    const uint8_t *h = sw_rd_get_ptr(&r, len);
    if (r.err) {
      err = sw_rd_end(&r, "PEERS", diag);
      goto fail;
    }
    if (z8) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: PEERS padding is not zero");
      goto fail;
    }
    if ((err = sw__peer_check(out->peers, i, h, len, diag)) != 0)
      goto fail;
    memcpy(a->host, h, len);
    a->host[len] = '\0';
  }
  if ((err = sw_rd_end(&r, "PEERS", diag)) != 0)
    goto fail;
  return 0;
fail:
  sw_proto_peers_free(out);
  return err;
}

/* PEER_HELLO and PEER_CHALLENGE: an id and a nonce. */
static int
sw__encode_id_nonce(sw_msgbuf *b, int type, uint32_t id, const sw_msg_peer_hello *m,
                    sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, type, id);
  if (err)
    return sw_diag_set(diag, err, "proto: %s: %s", sw_wire_type_name(type), sw_strerror(err));
  sw_msgbuf_put_u32(b, m->id);
  sw_msgbuf_put_bytes(b, m->nonce, sizeof m->nonce);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_encode_peer_hello(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                           sw_diag *diag)
{
  return sw__encode_id_nonce(b, SW_MSG_PEER_HELLO, id, m, diag);
}

int
sw_proto_encode_peer_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                               sw_diag *diag)
{
  return sw__encode_id_nonce(b, SW_MSG_PEER_CHALLENGE, id, m, diag);
}

static int
sw__decode_id_nonce(sw_msg_peer_hello *out, const char *what, const uint8_t *p, size_t n,
                    sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  sw_rd_get_u32(&r, &out->id);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  return sw_rd_end(&r, what, diag);
}

int
sw_proto_decode_peer_hello(sw_msg_peer_hello *out, const uint8_t *p, size_t n,
                           sw_diag *diag)
{
  return sw__decode_id_nonce(out, "PEER_HELLO", p, n, diag);
}

int
sw_proto_encode_peer_auth(sw_msgbuf *b, uint32_t id, const sw_msg_peer_auth *m,
                          sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, SW_MSG_PEER_AUTH, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEER_AUTH: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->id);
  sw_msgbuf_put_bytes(b, m->mac, sizeof m->mac);
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_decode_peer_auth(sw_msg_peer_auth *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  sw_rd_get_u32(&r, &out->id);
  sw_rd_get_bytes(&r, out->mac, sizeof out->mac);
  return sw_rd_end(&r, "PEER_AUTH", diag);
}

/* ---- Any message ----------------------------------------------------------- */

static int
sw__decode_empty(const char *what, size_t n, sw_diag *diag)
{
  return n ? sw_diag_set(diag, SW_EPARSE, "proto: %s carries %zu bytes", what, n) : 0;
}

int
sw_proto_decode(sw_msg *out, const sw_msg_header *h, const uint8_t *p, sw_diag *diag)
{
  memset(out, 0, sizeof *out);
  if (!sw_wire_type_ok(h->type))
    return sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h->type);
  out->h = *h;
  size_t n = h->length;
  int err;
  switch ((sw_msg_type)h->type) {
  case SW_MSG_HELLO: err = sw_proto_decode_hello(&out->u.hello, p, n, diag); break;
  case SW_MSG_CHALLENGE: err = sw_proto_decode_challenge(&out->u.challenge, p, n, diag); break;
  case SW_MSG_AUTH:
  case SW_MSG_AUTH_OK: err = sw_proto_decode_auth(&out->u.auth, p, n, diag); break;
  case SW_MSG_AUTH_FAIL:
  case SW_MSG_BYE: err = sw__decode_empty(sw_wire_type_name(h->type), n, diag); break;
  case SW_MSG_SCENE: err = sw_proto_decode_scene(&out->u.scene, p, n, diag); break;
  case SW_MSG_ROWS: err = sw_proto_decode_rows(&out->u.rows, p, n, diag); break;
  case SW_MSG_DROP_ROWS: err = sw_proto_decode_drop_rows(&out->u.drop_rows, p, n, diag); break;
  case SW_MSG_FRAME: err = sw_proto_decode_frame(&out->u.frame, p, n, diag); break;
  case SW_MSG_STRIP: err = sw_proto_decode_strip(&out->u.strip, p, n, diag); break;
  case SW_MSG_BAND: err = sw_proto_decode_band(&out->u.band, p, n, diag); break;
  case SW_MSG_HEARTBEAT: err = sw_proto_decode_heartbeat(&out->u.heartbeat, p, n, diag); break;
  case SW_MSG_CALIBRATE: err = sw_proto_decode_calibrate(&out->u.calibrate, p, n, diag); break;
  case SW_MSG_CALIBRATE_RESULT:
    err = sw_proto_decode_calibrate_result(&out->u.calibrate_result, p, n, diag);
    break;
  case SW_MSG_ERROR: err = sw_proto_decode_error(&out->u.error, p, n, diag); break;
  case SW_MSG_PEER_PORT: err = sw_proto_decode_peer_port(&out->u.peer_port, p, n, diag); break;
  case SW_MSG_PEERS: err = sw_proto_decode_peers(&out->u.peers, p, n, diag); break;
  case SW_MSG_PEER_HELLO:
    err = sw_proto_decode_peer_hello(&out->u.peer_hello, p, n, diag);
    break;
  case SW_MSG_PEER_AUTH: err = sw_proto_decode_peer_auth(&out->u.peer_auth, p, n, diag); break;
  case SW_MSG_PEER_CHALLENGE:
    err = sw__decode_id_nonce(&out->u.peer_hello, "PEER_CHALLENGE", p, n, diag);
    break;
  default: err = sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h->type);
  }
  if (err)
    memset(out, 0, sizeof *out);
  return err;
}

void
sw_proto_msg_free(sw_msg *m)
{
  switch (m->h.type) {
  case SW_MSG_SCENE: sw_proto_scene_free(&m->u.scene); break;
  case SW_MSG_ROWS: sw_proto_rows_free(&m->u.rows); break;
  case SW_MSG_DROP_ROWS: sw_proto_drop_rows_free(&m->u.drop_rows); break;
  case SW_MSG_FRAME: sw_proto_frame_free(&m->u.frame); break;
  case SW_MSG_STRIP: sw_proto_strip_free(&m->u.strip); break;
  case SW_MSG_BAND: sw_proto_band_free(&m->u.band); break;
  case SW_MSG_PEERS: sw_proto_peers_free(&m->u.peers); break;
  default: break;
  }
  memset(m, 0, sizeof *m);
}
