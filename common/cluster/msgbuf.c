/* msgbuf.c: the growable message buffer and its little-endian writer
 * (sw_msgbuf.h). */
#include "sw_msgbuf.h"

#include <stdlib.h>
#include <string.h>

#include "sw_le.h"
#include "sw_wire.h"

void
sw_msgbuf_init(sw_msgbuf *b)
{
  memset(b, 0, sizeof *b);
}

void
sw_msgbuf_free(sw_msgbuf *b)
{
  free(b->p);
  memset(b, 0, sizeof *b);
}

void
sw_msgbuf_clear(sw_msgbuf *b)
{
  b->n = 0;
  b->start = 0;
  b->open = 0;
  b->err = 0;
}

int
sw_msgbuf_reserve(sw_msgbuf *b, size_t extra)
{
  size_t need;
  if (sw_size_add(&need, b->n, extra))
    return SW_ETOOBIG;
  if (need <= b->cap)
    return 0;
  size_t cap = b->cap ? b->cap : 256;
  while (cap < need)
    cap = cap > SIZE_MAX / 2 ? need : cap * 2;
  uint8_t *p = realloc(b->p, cap);
  if (p == NULL)
    return SW_ENOMEM;
  b->p = p;
  b->cap = cap;
  return 0;
}

/* Room for n more bytes of the open message, or the sticky error. */
static uint8_t *
sw__put(sw_msgbuf *b, size_t n)
{
  if (b->err)
    return NULL;
  if (!b->open) {
    b->err = SW_EINVAL;
    return NULL;
  }
  int err = sw_msgbuf_reserve(b, n);
  if (err) {
    b->err = err;
    return NULL;
  }
  uint8_t *p = b->p + b->n;
  b->n += n;
  return p;
}

int
sw_msgbuf_begin(sw_msgbuf *b, int type, uint32_t id)
{
  if (b->open)
    sw_msgbuf_abort(b);
  if (!sw_wire_type_ok(type))
    return SW_EINVAL;
  int err = sw_msgbuf_reserve(b, SW_PROTO_HEADER_SIZE);
  if (err)
    return err;
  b->start = b->n;
  b->open = 1;
  b->err = 0;
  uint8_t *p = b->p + b->n;
  sw_le_st32(p, SW_PROTO_MAGIC);
  sw_le_st16(p + 4, SW_PROTO_VERSION);
  sw_le_st16(p + 6, (uint16_t)type);
  sw_le_st32(p + 8, 0);
  sw_le_st32(p + 12, id);
  b->n += SW_PROTO_HEADER_SIZE;
  return 0;
}

int
sw_msgbuf_put_u8(sw_msgbuf *b, uint8_t v)
{
  uint8_t *p = sw__put(b, 1);
  if (p)
    p[0] = v;
  return b->err;
}

int
sw_msgbuf_put_u16(sw_msgbuf *b, uint16_t v)
{
  uint8_t *p = sw__put(b, 2);
  if (p)
    sw_le_st16(p, v);
  return b->err;
}

int
sw_msgbuf_put_u32(sw_msgbuf *b, uint32_t v)
{
  uint8_t *p = sw__put(b, 4);
  if (p)
    sw_le_st32(p, v);
  return b->err;
}

int
sw_msgbuf_put_u64(sw_msgbuf *b, uint64_t v)
{
  uint8_t *p = sw__put(b, 8);
  if (p)
    sw_le_st64(p, v);
  return b->err;
}

int
sw_msgbuf_put_i32(sw_msgbuf *b, int32_t v)
{
  return sw_msgbuf_put_u32(b, (uint32_t)v);
}

int
sw_msgbuf_put_f32(sw_msgbuf *b, float v)
{
  return sw_msgbuf_put_u32(b, sw_le_f32_bits(v));
}

int
sw_msgbuf_put_f64(sw_msgbuf *b, double v)
{
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  return sw_msgbuf_put_u64(b, u);
}

int
sw_msgbuf_put_bytes(sw_msgbuf *b, const void *src, size_t n)
{
  uint8_t *p = sw__put(b, n);
  if (p && n)
    memcpy(p, src, n);
  return b->err;
}

void
sw_msgbuf_abort(sw_msgbuf *b)
{
  if (b->open)
    b->n = b->start;
  b->open = 0;
  b->err = 0;
}

int
sw_msgbuf_finish(sw_msgbuf *b, sw_diag *diag)
{
  if (!b->open)
    return sw_diag_set(diag, SW_EINVAL, "proto: finish without begin");
  int err = b->err;
  uint8_t *h = b->p + b->start;
  int type = sw_le_ld16(h + 6);
  size_t len = b->n - b->start - SW_PROTO_HEADER_SIZE;
  if (err) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, err, "proto: building %s: %s", sw_wire_type_name(type),
                       sw_strerror(err));
  }
  if (len > sw_wire_max_payload(type) || len < sw_wire_min_payload(type)) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, len > sw_wire_max_payload(type) ? SW_ETOOBIG : SW_EINVAL,
                       "proto: %s payload of %zu bytes is outside [%lu, %lu]",
                       sw_wire_type_name(type), len, (unsigned long)sw_wire_min_payload(type),
                       (unsigned long)sw_wire_max_payload(type));
  }
  sw_le_st32(h + 8, (uint32_t)len);
  b->open = 0;
  return 0;
}
