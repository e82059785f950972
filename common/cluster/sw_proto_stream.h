/* sw_proto_stream.h: the incremental stream decoder (proto_stream.c):
 * whole messages out of bytes in whatever chunks a socket delivers them.
 *
 * The stream owns its payload buffer (until sw_proto_stream_take hands it
 * over) and borrows its sw_proto_conn, which must outlive it.
 */
#ifndef SW_PROTO_STREAM_H
#define SW_PROTO_STREAM_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"
#include "sw_proto_conn.h"
#include "sw_wire.h"

struct sw_msg;   /* sw_proto.h */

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
int sw_proto_stream_decode(sw_proto_stream *s, struct sw_msg *out, sw_diag *diag);

/* Called by sw_proto_stream_feed_all for each complete message, decoded
 * (it is freed when the call returns).  Returns 0 to go on, > 0 to stop
 * feeding (the connection is closing), or a negative error. */
typedef int (*sw_proto_stream_fn)(void *arg, struct sw_msg *m, sw_diag *diag);
/* Feeds data[0..n) through s, decoding every complete message and calling
 * fn on it: the read loop of every connection.  Returns 0 when every byte
 * was fed or fn asked to stop, else the first error: the stream's (see
 * sw_proto_stream_feed), the decoder's (then s->ready is still set and
 * s->hdr names the message that failed) or fn's. */
int sw_proto_stream_feed_all(sw_proto_stream *s, const void *data, size_t n,
                             sw_proto_stream_fn fn, void *arg, sw_diag *diag);

#endif
