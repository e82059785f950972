/* sw_rd.h: the reader (rd.c): bounded little-endian reads over one payload.
 *
 * The reader borrows the payload (it never copies or frees it) and never
 * reads past its end; the decoders (sw_proto.h) read their fixed fields
 * through it and end with sw_rd_end.
 */
#ifndef SW_RD_H
#define SW_RD_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"

/* A bounded reader over one payload.  Every get fails with SW_ETRUNC (and
 * stores 0) instead of reading past n; the first failure sticks in err. */
typedef struct sw_rd {
  const uint8_t *p;
  size_t n, off;
  int err;
} sw_rd;

void sw_rd_init(sw_rd *r, const void *p, size_t n);
size_t sw_rd_left(const sw_rd *r);
int sw_rd_get_u8(sw_rd *r, uint8_t *v);
int sw_rd_get_u16(sw_rd *r, uint16_t *v);
int sw_rd_get_u32(sw_rd *r, uint32_t *v);
int sw_rd_get_u64(sw_rd *r, uint64_t *v);
int sw_rd_get_i32(sw_rd *r, int32_t *v);
int sw_rd_get_f32(sw_rd *r, float *v);
int sw_rd_get_f64(sw_rd *r, double *v);
int sw_rd_get_bytes(sw_rd *r, void *out, size_t n);
/* Points at the next n bytes in place; NULL (and SW_ETRUNC) if fewer remain. */
const uint8_t *sw_rd_get_ptr(sw_rd *r, size_t n);

/* A decoder's last step: SW_ETRUNC (with the payload's size in diag) when a
 * get ran past the end, SW_EPARSE when bytes are left over, else 0.  `what`
 * names the message ("HELLO"). */
int sw_rd_end(const sw_rd *r, const char *what, sw_diag *diag);

#endif
