/* sw_zbody.h: the zlib bodies of ROWS, STRIP and BAND (zbody.c), used only
 * by their codecs (sw_proto_scene.h, sw_proto_frame.h), and the run-coded
 * bodies of STRIP and BAND (protocol 7, SW_STRIP_BODY_RUNS).
 *
 * The writer streams little-endian values through deflate straight into the
 * open message of a sw_msgbuf (it owns its z_stream until sw_zbody_end, the
 * buffer stays the caller's), or, at SW_PROTO_LEVEL_RAW, appends them as they are
 * (no zlib stream: no framing, no adler32; only for a message whose fields
 * say its body is raw).  sw_zbody_inflate returns a fresh buffer the caller
 * owns, never larger than the size the message's fields imply.
 *
 * A run-coded body (sw_zbody_init_runs) leaves out the transparent pixels,
 * those whose every channel's bits are zero (a -0 is kept: the image stays
 * bit for bit): over the body's pixels in order (its rows one after
 * another), u32 nruns, then nruns times (u32 skip, u32 count, count pixels
 * of `channels` little-endian f32), the end of the payload; skip zero
 * pixels come before each run, the pixels after the last run are zero,
 * count >= 1 and only the first run may have skip 0.  The count of runs
 * makes a body cut after a whole run an error, not an image with a hole.  No zlib: a copy on both ends, and
 * bonsai's strips, 71% transparent, go in 0.3 of their raw bytes.
 */
#ifndef SW_ZBODY_H
#define SW_ZBODY_H

#include <stddef.h>
#include <stdint.h>

#include <zlib.h>

#include "sw_error.h"
#include "sw_le.h"
#include "sw_msgbuf.h"
#include "sw_wire.h"

/* Streams little-endian values through deflate into a message buffer. */
typedef struct sw_zbody {
  z_stream z;
  sw_msgbuf *b;
  uint8_t tmp[16384];
  size_t tn;
  int err;
  int live;
  int raw;      /* SW_PROTO_LEVEL_RAW: the bytes go into the message as they are */
  /* Run-coded (sw_zbody_init_runs): pixels of ch floats, the zero pixels
   * pending before the next run, and the open run's count and the
   * message offset it is patched in at (a run goes on across calls). */
  int runs, ch, open;
  uint64_t skip;
  uint32_t cnt, nruns;
  size_t cnt_at, nruns_at;
} sw_zbody;

/* Begins a body at zlib level (-1 default, 0..9) or SW_PROTO_LEVEL_RAW: SW_EINVAL
 * for another level, SW_ENOMEM when deflate cannot start (w->err holds it
 * too). */
int sw_zbody_init(sw_zbody *w, sw_msgbuf *b, int level);
/* Begins a run-coded body of pixels of `channels` (1..4) floats: then only
 * sw_zbody_f32s, each call a whole number of pixels, and sw_zbody_finish. */
int sw_zbody_init_runs(sw_zbody *w, sw_msgbuf *b, int channels);
/* Releases the deflate state (sw_zbody_finish calls it; call it alone only
 * to abandon a body). */
void sw_zbody_end(sw_zbody *w);
/* Deflates the staged bytes into the message (and finishes the stream when
 * `final`); a failure sticks in w->err and in the buffer's err. */
int sw_zbody_flush(sw_zbody *w, int final);
/* Ends the body: the final flush, then sw_zbody_end; a failure is left in
 * the buffer's err, which sw_msgbuf_finish reports. */
int sw_zbody_finish(sw_zbody *w);

/* Inflates exactly `want` bytes from src[0..n) into a fresh buffer *out
 * (free() it).  SW_EPARSE for a body that inflates to less, or that claims
 * more than deflate can expand, SW_ETOOBIG for one that inflates to more,
 * SW_ETRUNC for one that ends early; `what` names the message. */
int sw_zbody_inflate(uint8_t **out, size_t want, const uint8_t *src, size_t n,
                     const char *what, sw_diag *diag);

/* Decodes a run-coded body src[0..n) of npx pixels of `channels` floats
 * into dst (npx * channels host floats, the left-out pixels +0), each value
 * checked finite.  SW_ETRUNC for a body cut short (its count of runs, a
 * run's header or pixels), SW_EPARSE for a run of no pixels, one past the
 * npx pixels or adjacent to the one before, or bytes after the last run,
 * SW_ERANGE for a non-finite value; `what` names the message. */
int sw_zbody_unruns(float *dst, size_t npx, int channels, const uint8_t *src, size_t n,
                    const char *what, sw_diag *diag);

/* The bytes p's npx pixels of `channels` floats take run-coded. */
uint64_t sw_zbody_runs_bytes(const float *p, size_t npx, int channels);

/* Staging the body's values, inline: the writer's inner loop. */
static inline uint8_t *
sw_zbody_room(sw_zbody *w, size_t n)
{
  if (w->tn + n > sizeof w->tmp && sw_zbody_flush(w, 0))
    return NULL;
  if (w->err)
    return NULL;
  uint8_t *p = w->tmp + w->tn;
  w->tn += n;
  return p;
}

static inline void
sw_zbody_u16(sw_zbody *w, uint16_t v)
{
  uint8_t *p = sw_zbody_room(w, 2);
  if (p)
    sw_le_st16(p, v);
}

static inline void
sw_zbody_u32(sw_zbody *w, uint32_t v)
{
  uint8_t *p = sw_zbody_room(w, 4);
  if (p)
    sw_le_st32(p, v);
}

static inline void
sw_zbody_f32(sw_zbody *w, float v)
{
  sw_zbody_u32(w, sw_le_f32_bits(v));
}

/* n floats from p, the same bytes as n sw_zbody_f32 calls; on a
 * little-endian host copied in bulk (a float at a time cost some 60
 * instructions of a BAND's 700 000).  Run-coded: n / ch pixels, the zero
 * ones left out. */
int sw_zbody_f32s(sw_zbody *w, const float *p, size_t n);

#endif
