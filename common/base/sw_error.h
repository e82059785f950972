/* sw_error.h: the library's error codes and the diagnostic buffer.
 *
 * Every fallible function returns 0 on success or a negative SW_E* code, and
 * when the caller passes a non-NULL sw_diag it also writes one human-readable
 * line there naming the file, the line or field and what is wrong.  There is
 * no sticky global error state: the code that failed is the one returned.
 */
#ifndef SW_ERROR_H
#define SW_ERROR_H

#include <stddef.h>

#define SW_ERRNO_MAP(XX)                                   \
  XX(NOMEM, 1, "out of memory")                            \
  XX(IO, 2, "input/output error")                          \
  XX(PARSE, 3, "malformed input")                          \
  XX(RANGE, 4, "value out of range")                       \
  XX(TOOBIG, 5, "size limit exceeded")                     \
  XX(TRUNC, 6, "truncated data")                           \
  XX(UNSUPPORTED, 7, "unsupported feature")                \
  XX(INVAL, 8, "invalid argument")                         \
  XX(NOTFOUND, 9, "not found")                             \
  XX(PROTO, 10, "protocol violation")                      \
  XX(AUTH, 11, "authentication failed")                    \
  XX(CANCELED, 12, "operation canceled")                   \
  XX(PEER, 13, "another worker is unreachable")

typedef enum {
  SW_OK = 0,
#define SW__ERR_ENUM(name, num, text) SW_E##name = -(num),
  SW_ERRNO_MAP(SW__ERR_ENUM)
#undef SW__ERR_ENUM
  SW_ERRNO_LAST = -14
} sw_errno;

/* Short text for an error code ("out of memory"); never NULL. */
const char *sw_strerror(int err);
/* Symbolic name of an error code ("SW_ENOMEM"); never NULL. */
const char *sw_err_name(int err);

/* Where a failing function explains itself.  Owned by the caller. */
typedef struct sw_diag {
  char msg[1024];
} sw_diag;

/* Formats into d->msg (printf-style) and returns err, so that a failing path
 * reads `return sw_diag_set(d, SW_EPARSE, "%s:%d: ...", ...)`.  d may be NULL. */
int sw_diag_set(sw_diag *d, int err, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Overflow-checked size arithmetic: return 0 and store the result, or return
 * SW_ETOOBIG and leave *out untouched. */
int sw_size_mul(size_t *out, size_t a, size_t b);
int sw_size_add(size_t *out, size_t a, size_t b);

/* Grows a buffer of *cap elements of elem bytes to hold need of them (the
 * contents are kept); 0, or SW_ENOMEM / SW_ETOOBIG with the buffer as it
 * was.  Buffers that are kept and reused frame after frame grow this way. */
int sw_grow(void **p, size_t *cap, size_t need, size_t elem);

#endif
