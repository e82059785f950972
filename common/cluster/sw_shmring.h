/* sw_shmring.h: a shared-memory ring for the pixel bodies of a local
 * worker's STRIPs and BANDs (shmring.c), so that on the coordinator's own
 * host a strip's floats cross neither zlib nor the kernel's socket copies.
 *
 * Who owns what.  The coordinator creates a ring for each worker it forks
 * (sw_shmring_create: an anonymous memfd, no name a stranger could open,
 * close-on-exec), hands the fd to that one child by inheritance
 * (coordinator/launch.c), and closes its copy: the mapping stays its own.
 * The worker maps the fd it was given (sw_shmring_attach) and closes it.
 * TCP stays the control channel: the STRIP's fixed fields go there, with
 * the body's place in the ring (SW_STRIP_BODY_SHM, sw_proto_frame.h)
 * instead of the zlib stream.
 *
 * The ring's bytes are addressed by a 64-bit position that only grows;
 * position p lives at byte p % size of the data area, and a body never
 * wraps.  Two counters in the mapping's header order the two sides:
 *   written   the worker's, stored (release) after a body's bytes: the
 *             coordinator reads no byte at or past it;
 *   released  the coordinator's, stored (release) once it has read a body:
 *             the worker writes no byte before position released + size.
 * A worker answers its strips in order on one TCP stream, so the
 * coordinator reads them in the order they were written and releases each
 * one's end before the next.  A body that does not fit the room left goes
 * over TCP as before (the worker never waits for the ring).
 *
 * Nothing the worker says is trusted: sw_shmring_read checks a body's
 * position and length against the ring (inside the data area, inside what
 * was written and not released, in order) before a byte is read, so a
 * lying or half-dead worker gets a clear error and is dropped, never a read
 * outside the mapping.  A worker that dies mid-write never sent the STRIP
 * that would name its bytes, and a dropped worker's ring is freed, never
 * read again.  The floats' values are the reader's to check (finite).
 */
#ifndef SW_SHMRING_H
#define SW_SHMRING_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"

typedef struct sw_shmring sw_shmring;

/* The data area's bytes by default: the bodies of several frames in
 * flight of a 1024^2 shaded frame (about 1.6 MB a frame), pages touched
 * only as far as they are written (the worker starts again at the front
 * whenever the ring is empty). */
#define SW_SHMRING_SIZE ((size_t)64 << 20)
#define SW_SHMRING_MIN ((size_t)4096)
#define SW_SHMRING_MAX ((size_t)1 << 32)

/* Coordinator: a new ring of `size` data bytes (SW_SHMRING_MIN ..
 * SW_SHMRING_MAX, rounded up to pages) on a fresh close-on-exec memfd,
 * mapped; sw_shmring_fd gives the fd for the child, sw_shmring_close_fd
 * closes this process's copy (the mapping stays). */
int sw_shmring_create(sw_shmring **out, size_t size, sw_diag *diag);
int sw_shmring_fd(const sw_shmring *r);
void sw_shmring_close_fd(sw_shmring *r);
/* Worker: maps the ring on fd (checked: its size, its header) and closes
 * fd, whatever the outcome. */
int sw_shmring_attach(sw_shmring **out, int fd, sw_diag *diag);
/* Unmaps (and closes the fd if still open); accepts NULL. */
void sw_shmring_free(sw_shmring *r);
size_t sw_shmring_size(const sw_shmring *r);

/* Worker: room for n bytes (n > 0).  0 with *pos and *p (n bytes to fill,
 * 16-byte aligned), then sw_shmring_commit(r, *pos + n) once they are
 * written; 1 when they do not fit now (send the body over TCP). */
int sw_shmring_reserve(sw_shmring *r, size_t n, uint64_t *pos, void **p);
void sw_shmring_commit(sw_shmring *r, uint64_t end);

/* Coordinator: the n bytes a message says the worker wrote at pos, checked
 * as above (SW_EPROTO naming what is wrong, `what` the message).  Call
 * sw_shmring_release(r, pos + n) when done with them. */
int sw_shmring_read(sw_shmring *r, uint64_t pos, uint64_t n, const void **p,
                    const char *what, sw_diag *diag);
void sw_shmring_release(sw_shmring *r, uint64_t end);

/* Bodies read and bytes, since creation (the coordinator's counts). */
uint64_t sw_shmring_reads(const sw_shmring *r);

/* Whether n floats are all finite (what the TCP decoder checks of every
 * value; here over the mapping's bytes, one pass). */
int sw_shmring_finite(const float *v, size_t n);

#endif
