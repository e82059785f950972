/* proto_stream.c: the incremental stream decoder (sw_proto_stream.h). */
#include "sw_proto_stream.h"

#include <stdlib.h>
#include <string.h>

#include "sw_proto.h"

void
sw_proto_stream_init(sw_proto_stream *s, size_t cap, sw_proto_conn *conn)
{
  memset(s, 0, sizeof *s);
  s->cap = cap;
  s->conn = conn;
}

void
sw_proto_stream_destroy(sw_proto_stream *s)
{
  free(s->buf);
  s->buf = NULL;
  s->bcap = 0;
  s->bn = 0;
}

uint8_t *
sw_proto_stream_take(sw_proto_stream *s)
{
  if (!s->ready || s->hdr.length == 0)
    return NULL;
  uint8_t *p = s->buf;
  s->buf = NULL;
  s->bcap = 0;
  return p;
}

int
sw_proto_stream_decode(sw_proto_stream *s, sw_msg *out, sw_diag *diag)
{
  sw_msg_header h = s->hdr;
  uint8_t *payload = sw_proto_stream_take(s);   /* NULL when empty */
  static const uint8_t none[1] = { 0 };
  memset(out, 0, sizeof *out);
  int err = sw_proto_decode(out, &h, payload != NULL ? payload : none, diag);
  free(payload);
  if (err)
    sw_proto_msg_free(out);
  return err;
}

int
sw_proto_stream_feed(sw_proto_stream *s, const void *data, size_t n, size_t *used,
                     sw_diag *diag)
{
  const uint8_t *p = data;
  size_t off = 0;
  *used = 0;
  if (s->err)
    return sw_diag_set(diag, s->err, "proto: stream already failed: %s", sw_strerror(s->err));
  if (s->ready) {
    s->ready = 0;
    s->have_header = 0;
    s->hn = 0;
    s->bn = 0;
  }
  if (!s->have_header) {
    size_t k = SW_PROTO_HEADER_SIZE - s->hn;
    if (k > n)
      k = n;
    memcpy(s->hbuf + s->hn, p, k);
    s->hn += k;
    off += k;
    *used = off;
    if (s->hn < SW_PROTO_HEADER_SIZE)
      return 0;
    int err = sw_wire_parse_header(s->hbuf, &s->hdr, diag);
    if (!err && s->cap != 0 && s->hdr.length > s->cap)
      err = sw_diag_set(diag, SW_ETOOBIG,
                        "proto: %s declares %lu payload bytes, this connection takes %zu",
                        sw_wire_type_name(s->hdr.type), (unsigned long)s->hdr.length, s->cap);
    if (!err && s->conn != NULL)
      err = sw_proto_conn_expect(s->conn, s->hdr.type, diag);
    if (err)
      return s->err = err;
    s->have_header = 1;
    s->bn = 0;
  }
  size_t want = s->hdr.length - s->bn;
  size_t k = n - off < want ? n - off : want;
  if (k > 0) {
    if (s->bn + k > s->bcap) {
      /* Grow with what arrived (doubling), never past the declared length. */
      size_t ncap = s->bcap ? s->bcap : 4096;
      while (ncap < s->bn + k)
        ncap *= 2;
      if (ncap > s->hdr.length)
        ncap = s->hdr.length;
      uint8_t *nb = realloc(s->buf, ncap);
      if (nb == NULL)
        return s->err = sw_diag_set(diag, SW_ENOMEM, "proto: out of memory for a %s",
                                    sw_wire_type_name(s->hdr.type));
      s->buf = nb;
      s->bcap = ncap;
    }
    memcpy(s->buf + s->bn, p + off, k);
    s->bn += k;
    off += k;
  }
  *used = off;
  if (s->bn < s->hdr.length)
    return 0;
  s->ready = 1;
  return 1;
}

int
sw_proto_stream_feed_all(sw_proto_stream *s, const void *data, size_t n, sw_proto_stream_fn fn,
                         void *arg, sw_diag *diag)
{
  const uint8_t *p = data;
  size_t off = 0;
  while (off < n) {
    size_t used = 0;
    int r = sw_proto_stream_feed(s, p + off, n - off, &used, diag);
    off += used;
    if (r < 0)
      return r;
    if (r == 0)
      continue;
    sw_msg m;
    int err = sw_proto_stream_decode(s, &m, diag);
    if (err)
      return err;
    err = fn(arg, &m, diag);
    sw_proto_msg_free(&m);
    if (err < 0)
      return err;
    if (err > 0)
      break;
  }
  return 0;
}
