/* test_tf.c: the .tf parser (every error path, with its line), the loader,
 * evaluation, the exact largest alpha and the presets. */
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

#include "sw_test.h"
#include "sw_tf.h"

/* cmocka 1.1 has no assert_double_equal. */
#define assert_close(a, b, eps) check_close((a), (b), (eps), __FILE__, __LINE__)

static void
check_close(double a, double b, double eps, const char *file, int line)
{
  if (!(fabs(a - b) <= eps))
    fail_msg("%s:%d: %.17g != %.17g (tolerance %g)", file, line, a, b, eps);
}

static sw_tf *
parse_ok(const char *text)
{
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  int err = sw_tf_parse(&tf, text, strlen(text), "t.tf", &d);
  if (err != 0)
    fail_msg("unexpected error %d: %s", err, d.msg);
  assert_non_null(tf);
  return tf;
}

static void
test_parse_gray(void **state)
{
  (void)state;
  sw_tf *tf = parse_ok("# a comment\n"
                       "\n"
                       "  0   0    0   # trailing comment\n"
                       "\t100 0.5 0.25\r\n"
                       "   \t \n"
                       "200 1 1e0");   /* no final newline */
  assert_int_equal(tf->channels, 1);
  assert_int_equal(tf->npoints, 3);
  assert_true(tf->value[0] == 0 && tf->value[1] == 100 && tf->value[2] == 200);
  assert_true(tf->alpha[0] == 0 && tf->alpha[1] == 0.5 && tf->alpha[2] == 1);
  assert_true(tf->color[0] == 0 && tf->color[1] == 0.25 && tf->color[2] == 1);
  sw_tf_free(tf);
}

static void
test_parse_rgb(void **state)
{
  (void)state;
  sw_tf *tf = parse_ok("-5.5 0 1 0 0\n+.5 .25 0 1 0\n1e3 1.0 0 0 1\n");
  assert_int_equal(tf->channels, 3);
  assert_int_equal(tf->npoints, 3);
  assert_true(tf->value[0] == -5.5 && tf->value[1] == 0.5 && tf->value[2] == 1000);
  assert_true(tf->color[3 * 1 + 1] == 1 && tf->color[3 * 2 + 2] == 1);
  assert_true(tf->color[0] == 1 && tf->color[1] == 0 && tf->color[5] == 0);
  sw_tf_free(tf);

  /* Underflow is not an error: it is the nearest double, 0 or subnormal. */
  tf = parse_ok("1e-400 1e-999 -0\n");
  assert_true(tf->value[0] == 0 && tf->alpha[0] == 0 && tf->color[0] == 0);
  sw_tf_free(tf);
}

typedef struct bad_case {
  const char *text;
  int err;
  const char *where;   /* "t.tf:LINE:" */
  const char *what;    /* a word of the message */
} bad_case;

static void
test_parse_errors(void **state)
{
  (void)state;
  static const bad_case cases[] = {
    { "", SW_EPARSE, "t.tf:1:", "no control points" },
    { "# nothing\n\n   \n", SW_EPARSE, "t.tf:3:", "no control points" },
    { "0 0 0\n1 nan 0\n", SW_EPARSE, "t.tf:2:", "alpha" },
    { "0 0 0\n1 0 NaN\n", SW_EPARSE, "t.tf:2:", "gray" },
    { "inf 0 0\n", SW_EPARSE, "t.tf:1:", "value" },
    { "0 0 0\n-infinity 0 0\n", SW_EPARSE, "t.tf:2:", "value" },
    { "1e999 0 0\n", SW_ERANGE, "t.tf:1:", "overflows" },
    { "0x10 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { "1.0abc 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { "1 0.5x 0\n", SW_EPARSE, "t.tf:1:", "alpha" },
    { "1e 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { ". 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { "+ 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { "1,5 0 0\n", SW_EPARSE, "t.tf:1:", "not a decimal" },
    { "0 0 0\n\n1 0 0 0\n", SW_EPARSE, "t.tf:3:", "4 fields" },
    { "0 0 0 0 0 0\n", SW_EPARSE, "t.tf:1:", "too many fields" },
    { "0 0 0 0 0 0 0 0 0\n", SW_EPARSE, "t.tf:1:", "too many fields" },
    { "0 0\n", SW_EPARSE, "t.tf:1:", "2 fields" },
    { "7\n", SW_EPARSE, "t.tf:1:", "1 field:" },
    { "0 0 0\n1 0 0\n2 0 1 1 1\n", SW_EPARSE, "t.tf:3:", "line 1" },
    { "# x\n0 0 1 1 1\n1 0 0\n", SW_EPARSE, "t.tf:3:", "same form" },
    { "0 0 0\n1 0 0\n1 0 0\n", SW_ERANGE, "t.tf:3:", "strictly increase" },
    { "0 0 0\n1 0 0\n0.5 0 0\n", SW_ERANGE, "t.tf:3:", "strictly increase" },
    { "0 1.5 0\n", SW_ERANGE, "t.tf:1:", "alpha" },
    { "0 -0.1 0\n", SW_ERANGE, "t.tf:1:", "alpha" },
    { "0 0 2\n", SW_ERANGE, "t.tf:1:", "gray" },
    { "0 0 0 0 0\n1 0 0 1.01 0\n", SW_ERANGE, "t.tf:2:", "g 1.01" },
    { "0 0 0 0 -1\n", SW_ERANGE, "t.tf:1:", "b -1" },
    { "0 0 0\n1 0 1 1 # 1 1\n", SW_EPARSE, "t.tf:2:", "4 fields" },
    { "0 0 0\n2 0.5 0.5junk\n", SW_EPARSE, "t.tf:2:", "'0.5junk'" },
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    sw_tf *tf = (sw_tf *)&tf;   /* must be reset to NULL */
    sw_diag d = { "" };
    int err = sw_tf_parse(&tf, cases[i].text, strlen(cases[i].text), "t.tf", &d);
    if (err != cases[i].err || strncmp(d.msg, cases[i].where, strlen(cases[i].where)) != 0 ||
        strstr(d.msg, cases[i].what) == NULL)
      fail_msg("case %zu (%s): got %d '%s', want %d '%s ... %s'", i, cases[i].text,
               err, d.msg, cases[i].err, cases[i].where, cases[i].what);
    assert_null(tf);
  }
}

static void
test_parse_limits(void **state)
{
  (void)state;
  sw_diag d;
  sw_tf *tf = NULL;

  /* A NUL byte inside the text (len covers it). */
  static const char nul[] = "0 0 0\n1 0\0 0\n";
  assert_int_equal(sw_tf_parse(&tf, nul, sizeof nul - 1, "n", &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "n:2:"));
  assert_null(tf);

  /* A line of 4096 bytes is fine (a long comment); 4097 is not. */
  char *buf = malloc(3 * 4100);
  assert_non_null(buf);
  strcpy(buf, "0 0 0 #");
  memset(buf + 7, 'x', 4096 - 7);
  buf[4096] = '\n';
  strcpy(buf + 4097, "1 1 1 #");
  memset(buf + 4097 + 7, 'y', 4097 - 7);
  buf[4097 + 4097] = '\n';
  assert_int_equal(sw_tf_parse(&tf, buf, 4097, "long", &d), 0);
  sw_tf_free(tf);
  tf = NULL;
  assert_int_equal(sw_tf_parse(&tf, buf, 4097 + 4098, "long", &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "long:2:"));
  assert_null(tf);
  free(buf);

  /* SW_TF_MAX_POINTS lines parse; one more does not. */
  size_t n = SW_TF_MAX_POINTS + 1, cap = n * 16 + 1, len = 0;
  char *big = malloc(cap);
  assert_non_null(big);
  for (size_t i = 0; i < n; i++)
    len += (size_t)snprintf(big + len, cap - len, "%zu 0.5 1\n", i);
  size_t len_max = len - strlen("65536 0.5 1\n");
  assert_int_equal(sw_tf_parse(&tf, big, len_max, "many", &d), 0);
  assert_int_equal(tf->npoints, SW_TF_MAX_POINTS);
  assert_true(tf->value[SW_TF_MAX_POINTS - 1] == SW_TF_MAX_POINTS - 1);
  sw_tf_free(tf);
  tf = NULL;
  assert_int_equal(sw_tf_parse(&tf, big, len, "many", &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "many:65537:"));
  assert_null(tf);
  free(big);

  /* NULL arguments and a NULL name. */
  assert_int_equal(sw_tf_parse(NULL, "0 0 0", 5, "x", &d), SW_EINVAL);
  assert_int_equal(sw_tf_parse(&tf, "0 0", 3, NULL, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, ":1:"));
  /* And a NULL diag is fine. */
  assert_int_equal(sw_tf_parse(&tf, "0 0", 3, "x", NULL), SW_EPARSE);
  sw_tf_free(NULL);
}

static void
test_load(void **state)
{
  (void)state;
  sw_diag d;
  sw_tf *tf = NULL;
  const char *path = sw_test_tmp_path(".tf");
  const char *text = "# bone\n0 0 1\n1000 0.5 1\n";
  sw_test_write_file(path, text, strlen(text));
  assert_int_equal(sw_tf_load(&tf, path, &d), 0);
  assert_int_equal(tf->npoints, 2);
  sw_tf_free(tf);
  tf = NULL;

  /* Errors name the file. */
  const char *bad = "0 0 0\n0 0 0\n";
  sw_test_write_file(path, bad, strlen(bad));
  assert_int_equal(sw_tf_load(&tf, path, &d), SW_ERANGE);
  char want[4200];
  snprintf(want, sizeof want, "%s:2:", path);
  assert_int_equal(strncmp(d.msg, want, strlen(want)), 0);
  assert_null(tf);

  /* Larger than 16 MiB (a sparse file: cheap). */
  assert_int_equal(truncate(path, ((off_t)16 << 20) + 1), 0);
  assert_int_equal(sw_tf_load(&tf, path, &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, path));
  assert_non_null(strstr(d.msg, "16 MiB"));
  /* Exactly 16 MiB is read whole: here a good line 1, then NUL bytes. */
  sw_test_write_file(path, "0 0 1\n", 6);
  assert_int_equal(truncate(path, (off_t)16 << 20), 0);
  assert_int_equal(sw_tf_load(&tf, path, &d), SW_ETOOBIG);   /* line too long */
  assert_non_null(strstr(d.msg, ":2: line longer"));
  assert_int_equal(remove(path), 0);

  /* Missing file, directory. */
  assert_int_equal(sw_tf_load(&tf, path, &d), SW_ENOTFOUND);
  assert_non_null(strstr(d.msg, path));
  assert_int_equal(sw_tf_load(&tf, "/", &d), SW_EIO);
  assert_non_null(strstr(d.msg, "/:"));
  assert_null(tf);
}

static void
test_eval(void **state)
{
  (void)state;
  sw_tf *tf = parse_ok("10 0.2 0 0 0\n20 0.6 1 0.5 0\n40 0.1 0 1 1\n");
  double a, c[3];
  /* Exact at the points. */
  for (size_t i = 0; i < 3; i++) {
    sw_tf_eval(tf, tf->value[i], &a, c);
    assert_true(a == tf->alpha[i]);
    for (int k = 0; k < 3; k++)
      assert_true(c[k] == tf->color[3 * i + (size_t)k]);
  }
  /* Linear between. */
  sw_tf_eval(tf, 15, &a, c);
  assert_close(a, 0.4, 1e-15);
  assert_close(c[0], 0.5, 1e-15);
  assert_close(c[1], 0.25, 1e-15);
  sw_tf_eval(tf, 35, &a, c);
  assert_close(a, 0.6 + 0.75 * (0.1 - 0.6), 1e-15);
  assert_close(c[2], 0.75, 1e-15);
  /* Held outside. */
  sw_tf_eval(tf, -1e300, &a, c);
  assert_true(a == 0.2 && c[0] == 0 && c[1] == 0);
  sw_tf_eval(tf, 9.999, &a, NULL);
  assert_true(a == 0.2);
  sw_tf_eval(tf, 1e300, &a, c);
  assert_true(a == 0.1 && c[1] == 1 && c[2] == 1);
  sw_tf_eval(tf, INFINITY, NULL, c);
  assert_true(c[2] == 1);
  /* NaN: nothing. */
  sw_tf_eval(tf, NAN, &a, c);
  assert_true(a == 0 && c[0] == 0 && c[1] == 0 && c[2] == 0);
  sw_tf_free(tf);

  /* A single point holds everywhere. */
  tf = parse_ok("5 0.3 0.7\n");
  sw_tf_eval(tf, -100, &a, c);
  assert_true(a == 0.3 && c[0] == 0.7);
  sw_tf_eval(tf, 100, &a, c);
  assert_true(a == 0.3 && c[0] == 0.7);
  assert_true(sw_tf_max_alpha(tf, -1, 1) == 0.3);
  sw_tf_free(tf);
}

/* A random function of n gray points with irregular spacing. */
static sw_tf *
random_tf(size_t n, unsigned seed)
{
  srand(seed);
  size_t cap = n * 64 + 1, len = 0;
  char *text = malloc(cap);
  assert_non_null(text);
  double v = -50.0;
  for (size_t i = 0; i < n; i++) {
    v += 0.01 + 10.0 * rand() / (double)RAND_MAX;
    len += (size_t)snprintf(text + len, cap - len, "%.6f %.4f %.4f\n", v,
                            rand() / (double)RAND_MAX, rand() / (double)RAND_MAX);
  }
  sw_tf *tf = parse_ok(text);
  free(text);
  return tf;
}

/* sw_tf_eval against a linear scan, on a large random function. */
static void
test_eval_search(void **state)
{
  (void)state;
  sw_tf *tf = random_tf(1000, 7);
  double lo = tf->value[0] - 5, hi = tf->value[tf->npoints - 1] + 5;
  for (int k = 0; k < 20000; k++) {
    double v = lo + (hi - lo) * rand() / (double)RAND_MAX;
    double a, g;
    sw_tf_eval(tf, v, &a, &g);
    size_t i = 0;
    while (i + 1 < tf->npoints && tf->value[i + 1] <= v)
      i++;
    double want;
    if (v <= tf->value[0])
      want = tf->alpha[0];
    else if (i + 1 == tf->npoints)
      want = tf->alpha[i];
    else {
      double t = (v - tf->value[i]) / (tf->value[i + 1] - tf->value[i]);
      want = tf->alpha[i] + t * (tf->alpha[i + 1] - tf->alpha[i]);
    }
    assert_close(a, want, 1e-12);
    assert_true(a >= 0.0 && a <= 1.0 && g >= 0.0 && g <= 1.0);
  }
  sw_tf_free(tf);
}

/* sw_tf_max_alpha against brute force on random intervals, some inside one
 * segment, some spanning many, some outside the points, some reversed. */
static void
test_max_alpha(void **state)
{
  (void)state;
  sw_tf *tf = random_tf(40, 11);
  double v0 = tf->value[0], v1 = tf->value[tf->npoints - 1];
  for (int k = 0; k < 5000; k++) {
    double a = v0 - 20 + (v1 - v0 + 40) * rand() / (double)RAND_MAX;
    double w = (k % 3 == 0 ? 2.0 : k % 3 == 1 ? 30.0 : 300.0) * rand() / (double)RAND_MAX;
    double lo = a, hi = a + w;
    if (k % 7 == 0) {   /* an interval that starts or ends on a point */
      size_t i = (size_t)rand() % tf->npoints;
      lo = tf->value[i];
      hi = k % 2 ? lo : lo + w;
    }
    double m = k % 5 == 0 ? sw_tf_max_alpha(tf, hi, lo) : sw_tf_max_alpha(tf, lo, hi);

    /* Exact: the ends and the points inside. */
    double want, e;
    sw_tf_eval(tf, lo, &want, NULL);
    sw_tf_eval(tf, hi, &e, NULL);
    if (e > want)
      want = e;
    for (size_t i = 0; i < tf->npoints; i++)
      if (tf->value[i] >= lo && tf->value[i] <= hi && tf->alpha[i] > want)
        want = tf->alpha[i];
    assert_true(m == want);

    /* And it bounds dense samples from above, closely. */
    double brute = 0.0;
    for (int s = 0; s <= 400; s++) {
      double v = s == 400 ? hi : lo + (hi - lo) * s / 400.0;
      sw_tf_eval(tf, v, &e, NULL);
      if (e > brute)
        brute = e;
    }
    assert_true(brute <= m);
    /* A sample lies within (hi-lo)/400 of the argmax; slopes are < 100/0.01. */
    assert_true(m - brute <= (hi - lo) / 400.0 * 100.0 + 1e-12);
  }
  /* A NaN bound gives the largest alpha overall. */
  double all = 0;
  for (size_t i = 0; i < tf->npoints; i++)
    if (tf->alpha[i] > all)
      all = tf->alpha[i];
  assert_true(sw_tf_max_alpha(tf, NAN, 0) == all);
  assert_true(sw_tf_max_alpha(tf, -INFINITY, INFINITY) == all);
  sw_tf_free(tf);
}

static void
check_preset(const char *name, double vmin, double vmax)
{
  sw_tf *tf = NULL;
  sw_diag d;
  if (sw_tf_preset(&tf, name, vmin, vmax, &d) != 0)
    fail_msg("preset %s [%g, %g]: %s", name, vmin, vmax, d.msg);
  assert_true(tf->npoints >= 2);
  assert_true(tf->value[0] == vmin);
  assert_true(tf->value[tf->npoints - 1] == (vmax > vmin ? vmax : vmin + 1));
  for (size_t i = 0; i < tf->npoints; i++) {
    if (i > 0)
      assert_true(tf->value[i] > tf->value[i - 1]);
    assert_true(tf->alpha[i] >= 0 && tf->alpha[i] <= 1);
    for (int c = 0; c < tf->channels; c++) {
      double v = tf->color[i * (size_t)tf->channels + (size_t)c];
      assert_true(v >= 0 && v <= 1);
    }
  }
  /* Every preset is transparent at the bottom of the range (air, background). */
  double a;
  sw_tf_eval(tf, vmin, &a, NULL);
  assert_true(a == 0.0);
  sw_tf_free(tf);
}

static double
preset_alpha(sw_tf *tf, double f)
{
  double a;
  sw_tf_eval(tf, tf->value[0] + f * (tf->value[tf->npoints - 1] - tf->value[0]), &a, NULL);
  return a;
}

static void
test_presets(void **state)
{
  (void)state;
  const char *const *names = sw_tf_preset_names();
  size_t n = 0;
  for (; names[n] != NULL; n++) {
    check_preset(names[n], 0, 3272);
    check_preset(names[n], 0, 255);
    check_preset(names[n], 0, 202);
    check_preset(names[n], -1024, 3071);
    check_preset(names[n], 7, 7);   /* a constant volume */
  }
  assert_int_equal(n, 4);

  sw_tf *tf = NULL;
  sw_diag d;
  /* ct-bone: nothing below 0.36, ~0.9 from 0.45, alpha never decreases. */
  assert_int_equal(sw_tf_preset(&tf, "ct-bone", 0, 3272, &d), 0);
  assert_int_equal(tf->channels, 1);
  assert_true(preset_alpha(tf, 0.30) == 0.0 && preset_alpha(tf, 0.36) == 0.0);
  assert_true(preset_alpha(tf, 0.45) >= 0.85);
  for (int i = 1; i <= 1000; i++)
    assert_true(preset_alpha(tf, i / 1000.0) >= preset_alpha(tf, (i - 1) / 1000.0));
  /* cthead: soft tissue (1000) invisible, bone (1600) opaque. */
  double a;
  sw_tf_eval(tf, 1000, &a, NULL);
  assert_true(a == 0.0);
  sw_tf_eval(tf, 1600, &a, NULL);
  assert_true(a >= 0.85);
  sw_tf_free(tf);

  /* ct-skin: colour; soft tissue faint, bone a bit more. */
  assert_int_equal(sw_tf_preset(&tf, "ct-skin", 0, 3272, &d), 0);
  assert_int_equal(tf->channels, 3);
  double c[3];
  sw_tf_eval(tf, 950, &a, c);
  assert_true(a >= 0.05 && a <= 0.15);
  assert_true(c[0] > c[1] && c[1] > c[2]);   /* skin: red over green over blue */
  double bone;
  sw_tf_eval(tf, 1600, &bone, NULL);
  assert_true(bone > a && bone < 0.5);
  sw_tf_eval(tf, 300, &a, NULL);
  assert_true(a == 0.0);
  sw_tf_free(tf);

  /* mr and ramp: alpha and gray never decrease; ramp's gray is f. */
  static const char *const mono[] = { "mr", "ramp" };
  for (int p = 0; p < 2; p++) {
    assert_int_equal(sw_tf_preset(&tf, mono[p], 0, 202, &d), 0);
    for (size_t i = 1; i < tf->npoints; i++) {
      assert_true(tf->alpha[i] >= tf->alpha[i - 1]);
      assert_true(tf->color[i] >= tf->color[i - 1]);
    }
    if (p == 1) {
      for (int i = 0; i <= 100; i++) {
        double g;
        sw_tf_eval(tf, 2.02 * i, &a, &g);
        assert_close(g, i / 100.0, 1e-12);
        assert_close(a, i <= 10 ? 0.0 : 0.6 * (i / 100.0 - 0.1) / 0.9, 1e-12);
      }
    }
    sw_tf_free(tf);
  }

  /* Errors. */
  tf = (sw_tf *)&tf;
  assert_int_equal(sw_tf_preset(&tf, "bone", 0, 1, &d), SW_ENOTFOUND);
  assert_non_null(strstr(d.msg, "'bone'"));
  assert_null(tf);
  assert_int_equal(sw_tf_preset(&tf, "ramp", 1, 0, &d), SW_EINVAL);
  assert_int_equal(sw_tf_preset(&tf, "ramp", NAN, 1, &d), SW_EINVAL);
  assert_int_equal(sw_tf_preset(&tf, "ramp", 0, INFINITY, &d), SW_EINVAL);
  assert_int_equal(sw_tf_preset(&tf, "ramp", 1e300, 1e300, &d), SW_ERANGE);
  assert_null(tf);
}

static void
test_from_spec(void **state)
{
  (void)state;
  sw_tf *tf = NULL;
  sw_diag d;
  assert_int_equal(sw_tf_from_spec(&tf, "mr", 0, 202, &d), 0);
  assert_true(tf->value[tf->npoints - 1] == 202);
  sw_tf_free(tf);
  tf = NULL;

  const char *path = sw_test_tmp_path(".tf");
  sw_test_write_file(path, "3 0.5 0.5\n", 10);
  assert_int_equal(sw_tf_from_spec(&tf, path, 0, 202, &d), 0);
  assert_int_equal(tf->npoints, 1);
  assert_true(tf->value[0] == 3);
  sw_tf_free(tf);
  tf = NULL;
  assert_int_equal(remove(path), 0);

  assert_int_equal(sw_tf_from_spec(&tf, path, 0, 1, &d), SW_ENOTFOUND);
  assert_non_null(strstr(d.msg, path));
  assert_non_null(strstr(d.msg, "preset"));
  assert_int_equal(sw_tf_from_spec(&tf, "ct-bones", 0, 1, &d), SW_ENOTFOUND);
  assert_int_equal(sw_tf_from_spec(&tf, NULL, 0, 1, &d), SW_EINVAL);
  assert_null(tf);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_parse_gray),
    cmocka_unit_test(test_parse_rgb),
    cmocka_unit_test(test_parse_errors),
    cmocka_unit_test(test_parse_limits),
    cmocka_unit_test(test_load),
    cmocka_unit_test(test_eval),
    cmocka_unit_test(test_eval_search),
    cmocka_unit_test(test_max_alpha),
    cmocka_unit_test(test_presets),
    cmocka_unit_test(test_from_spec),
  };
  return cmocka_run_group_tests_name("tf", tests, NULL, NULL);
}
