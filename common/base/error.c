/* error.c: error names and texts, the diagnostic buffer, checked size math. */
#include "sw_error.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

const char *
sw_strerror(int err)
{
  switch (err) {
  case SW_OK: return "success";
#define SW__ERR_TEXT(name, num, text) case SW_E##name: return text;
  SW_ERRNO_MAP(SW__ERR_TEXT)
#undef SW__ERR_TEXT
  default: return "unknown error";
  }
}

const char *
sw_err_name(int err)
{
  switch (err) {
  case SW_OK: return "SW_OK";
#define SW__ERR_NAME(name, num, text) case SW_E##name: return "SW_E" #name;
  SW_ERRNO_MAP(SW__ERR_NAME)
#undef SW__ERR_NAME
  default: return "SW_EUNKNOWN";
  }
}

int
sw_diag_set(sw_diag *d, int err, const char *fmt, ...)
{
  if (d != NULL) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(d->msg, sizeof d->msg, fmt, ap);
    va_end(ap);
  }
  return err;
}

int
sw_size_mul(size_t *out, size_t a, size_t b)
{
  if (a != 0 && b > SIZE_MAX / a)
    return SW_ETOOBIG;
  *out = a * b;
  return 0;
}

int
sw_size_add(size_t *out, size_t a, size_t b)
{
  if (b > SIZE_MAX - a)
    return SW_ETOOBIG;
  *out = a + b;
  return 0;
}

int
sw_grow(void **p, size_t *cap, size_t need, size_t elem)
{
  if (need <= *cap)
    return 0;
  size_t bytes;
  if (sw_size_mul(&bytes, need, elem) != 0)
    return SW_ETOOBIG;
  void *q = realloc(*p, bytes);
  if (q == NULL)
    return SW_ENOMEM;
  *p = q;
  *cap = need;
  return 0;
}
