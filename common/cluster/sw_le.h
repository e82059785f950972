/* sw_le.h: little-endian loads and stores, inline (no file of its own).
 *
 * The protocol's wire is little-endian whatever the host: these read and
 * write integers byte by byte and move floats through their bit patterns,
 * so no cast depends on the host's order or alignment.  Used by the
 * protocol's writer (sw_msgbuf.h), reader (sw_rd.h), header (sw_wire.h),
 * zlib bodies (sw_zbody.h) and the decoders that rewrite bodies in place.
 */
#ifndef SW_LE_H
#define SW_LE_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

static inline uint16_t
sw_le_ld16(const uint8_t *p)
{
  return (uint16_t)(p[0] | (unsigned)p[1] << 8);
}

static inline uint32_t
sw_le_ld32(const uint8_t *p)
{
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static inline uint64_t
sw_le_ld64(const uint8_t *p)
{
  return (uint64_t)sw_le_ld32(p) | (uint64_t)sw_le_ld32(p + 4) << 32;
}

static inline void
sw_le_st16(uint8_t *p, uint16_t v)
{
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}

/* n values: a copy where the host is little-endian (a frame's rows are
 * megabytes of codes), else one by one. */
static inline void
sw_le_st16s(uint8_t *p, const uint16_t *v, size_t n)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  memcpy(p, v, n * sizeof *v);
#else
  for (size_t k = 0; k < n; k++)
    sw_le_st16(p + 2 * k, v[k]);
#endif
}

static inline void
sw_le_st32(uint8_t *p, uint32_t v)
{
  for (int i = 0; i < 4; i++)
    p[i] = (uint8_t)(v >> (8 * i));
}

static inline void
sw_le_st64(uint8_t *p, uint64_t v)
{
  sw_le_st32(p, (uint32_t)v);
  sw_le_st32(p + 4, (uint32_t)(v >> 32));
}

static inline uint32_t
sw_le_f32_bits(float f)
{
  uint32_t u;
  memcpy(&u, &f, sizeof u);
  return u;
}

static inline float
sw_le_bits_f32(uint32_t u)
{
  float f;
  memcpy(&f, &u, sizeof f);
  return f;
}

#endif
