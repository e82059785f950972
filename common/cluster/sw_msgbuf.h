/* sw_msgbuf.h: the writer (msgbuf.c): a growable buffer of complete
 * messages, each begun with its header, filled with little-endian values and
 * finished against its type's payload bounds (sw_wire.h).
 *
 * The buffer is the caller's and is reused frame after frame; its memory
 * is freed only by sw_msgbuf_free.  The encoders (sw_proto.h) append to it;
 * a transport writes b->p[0..n) out.
 */
#ifndef SW_MSGBUF_H
#define SW_MSGBUF_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"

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

#endif
