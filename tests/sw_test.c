/* sw_test.c: data folder lookup, temporary files and small fixtures for the tests. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sw_classify.h"
#include "sw_error.h"
#include "sw_image.h"
#include "sw_tf.h"
#include "sw_test.h"

static int
sw__is_dir(const char *p)
{
  struct stat st;
  return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

const char *
sw_test_data_dir(void)
{
  static char buf[4096];
  const char *env = getenv("SHEARWARP_DATA");
  if (env != NULL && env[0] != '\0')
    return sw__is_dir(env) ? env : NULL;
  /* Tests run from the repository root (make test). */
  snprintf(buf, sizeof buf, "../shared/data");
  return sw__is_dir(buf) ? buf : NULL;
}

const char *
sw_test_data_path(const char *name)
{
  static char buf[4][4096];
  static int next;
  const char *dir = sw_test_data_dir();
  if (dir == NULL) {
    const char *ci = getenv("CI");
    if (ci != NULL && strcmp(ci, "true") == 0)
      fail_msg("data folder missing (set SHEARWARP_DATA); CI requires it");
    print_message("data folder missing (set SHEARWARP_DATA): skipping\n");
    skip();
  }
  char *b = buf[next++ & 3];
  snprintf(b, sizeof buf[0], "%s/%s", dir, name);
  return b;
}

const char *
sw_test_tmp_path(const char *suffix)
{
  static char buf[8][4096];
  static unsigned next;
  const char *dir = getenv("TMPDIR");
  if (dir == NULL || dir[0] == '\0')
    dir = "/tmp";
  char *b = buf[next & 7];
  snprintf(b, sizeof buf[0], "%s/swtest-%ld-%u%s", dir, (long)getpid(), next, suffix);
  next++;
  return b;
}

sw_tf *
sw_test_tf(const char *text)
{
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  if (sw_tf_parse(&tf, text, strlen(text), "test.tf", &d) != 0)
    fail_msg("tf: %s", d.msg);
  return tf;
}

void
sw_test_write_file(const char *path, const void *data, size_t len)
{
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(data, 1, len, f), len);
  assert_int_equal(fclose(f), 0);
}

void
sw_test_expect_image(const sw_image *ref, const sw_image *img, double tol)
{
  assert_int_equal(img->width, ref->width);
  assert_int_equal(img->height, ref->height);
  assert_int_equal(img->channels, ref->channels);
  size_t np = (size_t)ref->width * (size_t)ref->height * (size_t)ref->channels;
  if (tol == 0.0) {
    assert_memory_equal(ref->px, img->px, np * sizeof(float));
    return;
  }
  double worst = 0.0;
  for (size_t k = 0; k < np; k++)
    worst = fmax(worst, fabs((double)img->px[k] - (double)ref->px[k]));
  assert_true(worst <= tol);
}

void
sw_test_row_cols(const struct sw_enc_row *r, int depth, uint16_t *codes, uint16_t *norm,
                 uint8_t *glen)
{
  const size_t cw = 2 * (size_t)depth;
  size_t colx = 0;
  for (uint32_t k = 0; k < r->nruns; k++) {
    for (size_t side = 0; side < cw; side++) {
      const size_t ix = sw_enc_side(r, k, colx, (int)side, depth);
      for (size_t x = 0; x <= r->runs[k].len; x++) {
        const size_t o = (colx + x) * cw + side;
        codes[o] = r->codes[ix + x];
        if (norm != NULL)
          norm[o] = r->norm[ix + x];
        if (glen != NULL)
          glen[o] = r->glen[ix + x];
      }
    }
    colx += r->runs[k].len + 1;
  }
}

void
sw_test_row_cols_equal(const struct sw_enc_row *a, int da, const struct sw_enc_row *b, int db,
                       int grad)
{
  const size_t n = a->ncols * 2 * (size_t)da;
  uint16_t *c[2] = { malloc(n * sizeof **c), malloc(n * sizeof **c) };
  uint16_t *g[2] = { malloc(n * sizeof **g), malloc(n * sizeof **g) };
  uint8_t *l[2] = { malloc(n), malloc(n) };
  assert_true(c[0] && c[1] && g[0] && g[1] && l[0] && l[1]);
  sw_test_row_cols(a, da, c[0], grad ? g[0] : NULL, grad ? l[0] : NULL);
  sw_test_row_cols(b, db, c[1], grad ? g[1] : NULL, grad ? l[1] : NULL);
  assert_memory_equal(c[0], c[1], n * sizeof **c);
  if (grad) {
    assert_memory_equal(g[0], g[1], n * sizeof **g);
    assert_memory_equal(l[0], l[1], n);
  }
  for (int i = 0; i < 2; i++) {
    free(c[i]);
    free(g[i]);
    free(l[i]);
  }
}
