/* shmring.c: the shared-memory ring of a local worker's strip bodies
 * (sw_shmring.h: who owns what, and what each side may trust).
 *
 * The mapping is one header page, then the data area.  The header holds a
 * magic, the data size and the two counters, each on its own cache line
 * (the two processes write one each).
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE   /* memfd_create */
#endif
#include "sw_shmring.h"

#include <errno.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#define SW__HDR 4096u
#define SW__ALIGN 64u
static const char sw__magic[8] = { 'S', 'W', 'S', 'H', 'M', 'R', 'G', '1' };

typedef struct {
  char magic[8];
  uint64_t size;                          /* data bytes */
  char pad0[48];
  _Atomic uint64_t written;               /* the worker's */
  char pad1[56];
  _Atomic uint64_t released;              /* the coordinator's */
} sw__hdr;

struct sw_shmring {
  int fd;
  uint8_t *map;
  size_t maplen, size;
  sw__hdr *h;
  uint8_t *data;
  /* The worker's: its next position, and where it last started again at
   * the front (every body before it was read then). */
  uint64_t wpos, restart;
  /* The coordinator's: the end of the last body it read, and the count. */
  uint64_t rpos, reads;
};

static size_t
sw__page(void)
{
  long p = sysconf(_SC_PAGESIZE);
  return p > 0 ? (size_t)p : 4096u;
}

static uint64_t
sw__up(uint64_t v, uint64_t a)
{
  return (v + a - 1) / a * a;
}

static int
sw__map(sw_shmring *r, size_t maplen, sw_diag *diag)
{
  void *m = mmap(NULL, maplen, PROT_READ | PROT_WRITE, MAP_SHARED, r->fd, 0);
  if (m == MAP_FAILED)
    return sw_diag_set(diag, SW_ENOMEM, "shm: mapping %zu bytes: %s", maplen, strerror(errno));
  r->map = m;
  r->maplen = maplen;
  r->h = (sw__hdr *)(void *)r->map;
  r->data = r->map + SW__HDR;
  return 0;
}

int
sw_shmring_create(sw_shmring **out, size_t size, sw_diag *diag)
{
  *out = NULL;
  if (size < SW_SHMRING_MIN || size > SW_SHMRING_MAX)
    return sw_diag_set(diag, SW_ERANGE, "shm: a ring of %zu bytes (%zu .. %zu)", size,
                       SW_SHMRING_MIN, SW_SHMRING_MAX);
  size = (size_t)sw__up(size, sw__page());
  sw_shmring *r = calloc(1, sizeof *r);
  if (r == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "shm: out of memory");
  r->fd = memfd_create("shearwarp-strips", MFD_CLOEXEC);
  if (r->fd < 0) {
    int e = errno;
    free(r);
    return sw_diag_set(diag, SW_EIO, "shm: memfd_create: %s", strerror(e));
  }
  int err = 0;
  if (ftruncate(r->fd, (off_t)(SW__HDR + size)) != 0)
    err = sw_diag_set(diag, SW_ENOMEM, "shm: sizing the ring to %zu bytes: %s", size,
                      strerror(errno));
  if (!err)
    err = sw__map(r, SW__HDR + size, diag);
  if (err) {
    sw_shmring_free(r);
    return err;
  }
  r->size = size;
  memcpy(r->h->magic, sw__magic, sizeof sw__magic);
  r->h->size = size;
  atomic_store_explicit(&r->h->written, 0, memory_order_relaxed);
  atomic_store_explicit(&r->h->released, 0, memory_order_release);
  *out = r;
  return 0;
}

int
sw_shmring_fd(const sw_shmring *r)
{
  return r->fd;
}

void
sw_shmring_close_fd(sw_shmring *r)
{
  if (r->fd >= 0)
    close(r->fd);
  r->fd = -1;
}

int
sw_shmring_attach(sw_shmring **out, int fd, sw_diag *diag)
{
  *out = NULL;
  struct stat st;
  if (fstat(fd, &st) != 0) {
    int e = errno;
    close(fd);
    return sw_diag_set(diag, SW_EIO, "shm: fd %d: %s", fd, strerror(e));
  }
  if (!S_ISREG(st.st_mode) || st.st_size < (off_t)(SW__HDR + SW_SHMRING_MIN) ||
      (uint64_t)st.st_size > SW__HDR + (uint64_t)SW_SHMRING_MAX) {
    close(fd);
    return sw_diag_set(diag, SW_EINVAL, "shm: fd %d is not a strip ring (%lld bytes)", fd,
                       (long long)st.st_size);
  }
  sw_shmring *r = calloc(1, sizeof *r);
  if (r == NULL) {
    close(fd);
    return sw_diag_set(diag, SW_ENOMEM, "shm: out of memory");
  }
  r->fd = fd;
  int err = sw__map(r, (size_t)st.st_size, diag);
  sw_shmring_close_fd(r);
  if (!err && (memcmp(r->h->magic, sw__magic, sizeof sw__magic) != 0 ||
               r->h->size != (uint64_t)st.st_size - SW__HDR))
    err = sw_diag_set(diag, SW_EINVAL, "shm: fd %d holds no strip ring (its header)", fd);
  if (err) {
    sw_shmring_free(r);
    return err;
  }
  r->size = (size_t)r->h->size;
  /* A worker started again on a ring (never today: each launch makes its
   * own) goes on after what was written. */
  r->wpos = r->restart = atomic_load_explicit(&r->h->written, memory_order_acquire);
  *out = r;
  return 0;
}

void
sw_shmring_free(sw_shmring *r)
{
  if (r == NULL)
    return;
  if (r->map != NULL)
    munmap(r->map, r->maplen);
  sw_shmring_close_fd(r);
  free(r);
}

size_t
sw_shmring_size(const sw_shmring *r)
{
  return r->size;
}

int
sw_shmring_reserve(sw_shmring *r, size_t n, uint64_t *pos, void **p)
{
  const uint64_t size = r->size;
  if (n == 0 || n > size)
    return 1;
  uint64_t rel = atomic_load_explicit(&r->h->released, memory_order_acquire);
  uint64_t at = r->wpos;
  if (rel >= at) {
    /* Everything written was read: start again at the front, where the
     * pages (and the caches) are warm. */
    at = sw__up(at, size);
    r->restart = at;
  }
  at = sw__up(at, SW__ALIGN);
  if (at % size + n > size)
    at = sw__up(at, size);   /* a body never wraps */
  /* The bytes not yet read lie in [max(rel, restart), wpos): this body
   * must end within one ring's size of their start. */
  uint64_t unread = rel > r->restart ? rel : r->restart;
  if (at + n > unread + size)
    return 1;
  *pos = at;
  *p = r->data + at % size;
  r->wpos = at + n;
  return 0;
}

void
sw_shmring_commit(sw_shmring *r, uint64_t end)
{
  atomic_store_explicit(&r->h->written, end, memory_order_release);
}

int
sw_shmring_read(sw_shmring *r, uint64_t pos, uint64_t n, const void **p, const char *what,
                sw_diag *diag)
{
  *p = NULL;
  const uint64_t size = r->size;
  uint64_t written = atomic_load_explicit(&r->h->written, memory_order_acquire);
  if (n == 0 || n > size || pos % size > size - n)
    return sw_diag_set(diag, SW_EPROTO, "shm: %s body of %llu bytes at %llu lies outside the "
                       "%llu-byte ring", what, (unsigned long long)n, (unsigned long long)pos,
                       (unsigned long long)size);
  if (pos < r->rpos)
    return sw_diag_set(diag, SW_EPROTO, "shm: %s body at %llu, before the last one's end %llu",
                       what, (unsigned long long)pos, (unsigned long long)r->rpos);
  if (pos > written || n > written - pos)
    return sw_diag_set(diag, SW_EPROTO, "shm: %s body [%llu, +%llu) not written yet (written "
                       "to %llu)", what, (unsigned long long)pos, (unsigned long long)n,
                       (unsigned long long)written);
  *p = r->data + pos % size;
  r->reads++;
  return 0;
}

void
sw_shmring_release(sw_shmring *r, uint64_t end)
{
  if (end > r->rpos)
    r->rpos = end;
  atomic_store_explicit(&r->h->released, r->rpos, memory_order_release);
}

uint64_t
sw_shmring_reads(const sw_shmring *r)
{
  return r->reads;
}

int
sw_shmring_finite(const float *v, size_t n)
{
  /* An exponent of all ones (Inf, NaN) is the one that carries into the
   * sign bit when one more exponent step is added: or-ing that sum over
   * the floats needs no branch and no compare, and 16 independent lanes
   * let the compiler vectorise it at -O2 (a float at a time cost 0.3 ms of
   * a bonsai frame's 1.6 MB). */
  uint32_t acc[16] = { 0 };
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    uint32_t b[16];
    memcpy(b, v + i, sizeof b);
    for (int k = 0; k < 16; k++)
      acc[k] |= (b[k] & 0x7f800000u) + 0x00800000u;
  }
  uint32_t bad = 0;
  for (; i < n; i++) {
    uint32_t b;
    memcpy(&b, v + i, sizeof b);
    bad |= (b & 0x7f800000u) + 0x00800000u;
  }
  for (int k = 0; k < 16; k++)
    bad |= acc[k];
  return (bad & 0x80000000u) == 0;
}
