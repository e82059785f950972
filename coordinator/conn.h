/* conn.h: one libuv TCP connection of the coordinator's, with its protocol
 * state, its stream decoder and the bytes its writes hold in flight.
 *
 * It reads (sw_proto_stream_feed_all: each complete message decoded and
 * handed to the owner), writes with a cap on the bytes in flight, and
 * closes: at once, or after what is queued has been written (then it reads
 * until the peer's EOF, so that unread bytes do not turn our close into a
 * reset that could overtake the last message).  What a connection means
 * (a worker, its deadlines) is its owner's: every event goes to the owner's
 * callbacks.  Handles follow libuv's rules: closed explicitly, and the owner
 * frees the memory only in `closed`, after pending writes have ended with
 * UV_ECANCELED.
 */
#ifndef SW_CONN_H
#define SW_CONN_H

#include <stddef.h>

#include <uv.h>

#include "sw_proto.h"

typedef struct sw_conn sw_conn;

typedef struct sw_conn_cbs {
  void (*message)(sw_conn *c, sw_msg *m);       /* a complete message (freed after) */
  void (*received)(sw_conn *c, size_t n);       /* n bytes arrived, before decoding */
  /* A write ended (ok: written, and c is not closing); strips and expected
   * are what sw_conn_write was given with it. */
  void (*written)(sw_conn *c, int ok, size_t len, int strips, double expected);
  void (*failed)(sw_conn *c, const char *why);  /* c must go (EOF, errors, malformed input) */
  void (*closed)(sw_conn *c);                   /* the handle is closed: free c now */
} sw_conn_cbs;

struct sw_conn {
  uv_tcp_t tcp;             /* tcp.data is this connection */
  const sw_conn_cbs *cb;
  void *data;               /* the owner's */
  sw_proto_conn pc;
  sw_proto_stream ps;
  uint8_t *rbuf;
  size_t inflight;          /* bytes held by unfinished uv_write requests */
  size_t write_cap;
  int closing;              /* closed or closing: nothing more is read or sent */
  int draining;             /* closing after a last message: read until the peer's EOF */
  char peer[80];            /* "ADDR:PORT" of the other end, "?" if unknown */
  char ip[64];              /* its address alone, "" if unknown */
};

/* A TCP handle on loop for role's side of the conversation; messages over
 * read_cap bytes are refused, writes over write_cap in flight fail. */
int sw_conn_init(sw_conn *c, uv_loop_t *loop, const sw_conn_cbs *cb, void *data,
                 sw_proto_role role, size_t read_cap, size_t write_cap);
/* Accepts from server and learns the peer's address; on failure *why says
 * why (the owner then closes c). */
int sw_conn_accept(sw_conn *c, uv_stream_t *server, const char **why);
/* Starts reading (and sets TCP_NODELAY). */
int sw_conn_start(sw_conn *c, const char **why);
/* Queues b's bytes, taking b's memory over (b is left empty); nothing on a
 * closing connection.  Over the cap or on a failed write, `failed` is
 * called and the error returned. */
int sw_conn_write(sw_conn *c, sw_msgbuf *b, int strips, double expected);
/* Closes now; pending writes end with UV_ECANCELED. */
void sw_conn_close(sw_conn *c);
/* Closes once what is queued has been written, and the peer has closed its
 * end (or sw_conn_force_close comes first). */
void sw_conn_shutdown(sw_conn *c);
void sw_conn_force_close(sw_conn *c);
/* Bytes wait in its socket that the loop has not read yet. */
int sw_conn_unread(const sw_conn *c);
/* Bytes of ours libuv has not yet written to its socket. */
size_t sw_conn_write_queue(const sw_conn *c);

#endif
