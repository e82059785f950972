/* rd.c: the bounded little-endian reader over one payload (sw_rd.h). */
#include "sw_rd.h"

#include <limits.h>
#include <string.h>

#include "sw_le.h"

void
sw_rd_init(sw_rd *r, const void *p, size_t n)
{
  r->p = p;
  r->n = n;
  r->off = 0;
  r->err = 0;
}

size_t
sw_rd_left(const sw_rd *r)
{
  return r->err ? 0 : r->n - r->off;
}

const uint8_t *
sw_rd_get_ptr(sw_rd *r, size_t n)
{
  if (r->err)
    return NULL;
  if (n > r->n - r->off) {
    r->err = SW_ETRUNC;
    return NULL;
  }
  const uint8_t *p = r->p + r->off;
  r->off += n;
  return p;
}

int
sw_rd_get_u8(sw_rd *r, uint8_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 1);
  *v = p ? p[0] : 0;
  return r->err;
}

int
sw_rd_get_u16(sw_rd *r, uint16_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 2);
  *v = p ? sw_le_ld16(p) : 0;
  return r->err;
}

int
sw_rd_get_u32(sw_rd *r, uint32_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 4);
  *v = p ? sw_le_ld32(p) : 0;
  return r->err;
}

int
sw_rd_get_u64(sw_rd *r, uint64_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 8);
  *v = p ? sw_le_ld64(p) : 0;
  return r->err;
}

int
sw_rd_get_i32(sw_rd *r, int32_t *v)
{
  uint32_t u;
  sw_rd_get_u32(r, &u);
  /* Two's complement without implementation-defined conversion. */
  *v = u <= INT32_MAX ? (int32_t)u : (int32_t)(u - 2147483648u) - INT32_MAX - 1;
  return r->err;
}

int
sw_rd_get_f32(sw_rd *r, float *v)
{
  uint32_t u;
  sw_rd_get_u32(r, &u);
  *v = sw_le_bits_f32(u);
  return r->err;
}

int
sw_rd_get_f64(sw_rd *r, double *v)
{
  uint64_t u;
  sw_rd_get_u64(r, &u);
  memcpy(v, &u, sizeof *v);
  return r->err;
}

int
sw_rd_get_bytes(sw_rd *r, void *out, size_t n)
{
  const uint8_t *p = sw_rd_get_ptr(r, n);
  if (p && n)
    memcpy(out, p, n);
  else if (n)
    memset(out, 0, n);
  return r->err;
}

int
sw_rd_end(const sw_rd *r, const char *what, sw_diag *diag)
{
  if (r->err)
    return sw_diag_set(diag, r->err, "proto: %s payload ends early (%zu bytes)", what, r->n);
  if (r->off != r->n)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s has %zu trailing bytes", what,
                       r->n - r->off);
  return 0;
}
