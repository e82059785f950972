/* rowext.c: the compact index of where an encoding's rows hold anything
 * (sw_rowext.h): one pass over the rows' headers and end runs. */
#include "sw_rowext.h"

#include <stdlib.h>

int
sw_rowext_build(sw_rowext **out, const sw_encoding *e, sw_diag *diag)
{
  *out = NULL;
  const size_t layers = e->layers, nj = e->n[1], ni = e->n[0];
  if (ni == 0 || ni > (size_t)INT32_MAX || nj > (size_t)INT32_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "rowext: %zu x %zu cells do not fit the index", ni, nj);
  size_t nrows;
  if (sw_size_mul(&nrows, layers, nj) != 0 || nrows != e->nrows)
    return sw_diag_set(diag, SW_EINVAL, "rowext: %zu rows, not %zu layers of %zu", e->nrows,
                       layers, nj);
  sw_rowext *x = calloc(1, sizeof *x);
  if (x == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "rowext: out of memory");
  x->layers = layers;
  x->nj = nj;
  x->row = malloc((nrows ? nrows : 1) * sizeof *x->row);
  x->layer = malloc((layers ? layers : 1) * sizeof *x->layer);
  if (x->row == NULL || x->layer == NULL) {
    sw_rowext_free(x);
    return sw_diag_set(diag, SW_ENOMEM, "rowext: out of memory for %zu rows", nrows);
  }
  const long last = (long)ni - 1;
  for (size_t k = 0; k < layers; k++) {
    sw_rowext_span ls = { 1, 0 };
    for (size_t j = 0; j < nj; j++) {
      long c0, c1;
      sw_rowext_of(&e->rows[k * nj + j], last, &c0, &c1);
      sw_rowext_span s = { 1, 0 };
      /* A row whose runs all lie past the last cell reads nothing. */
      if (c0 <= c1) {
        s.c0 = (int32_t)c0;
        s.c1 = (int32_t)c1;
        if (ls.c0 > ls.c1)
          ls.c0 = (int32_t)j;
        ls.c1 = (int32_t)j;
      }
      x->row[k * nj + j] = s;
    }
    x->layer[k] = ls;
  }
  *out = x;
  return 0;
}

void
sw_rowext_free(sw_rowext *x)
{
  if (x == NULL)
    return;
  free(x->row);
  free(x->layer);
  free(x);
}
