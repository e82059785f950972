/* test_hostile.c: the regression list of hostile inputs (issue 9).
 *
 * test_cases runs every line of tests/hostile/cases.txt (the format is
 * described there) against $SW_BIN/coordinator (bin/ by default; check-asan
 * passes its own build, so these run under ASan and UBSan too).  Each case
 * is run with a time limit and must: end (no hang), on no signal (no
 * crash), without a sanitizer report, with the exit status the table wants
 * and the error on one line of stderr; a failing run leaves no image, and
 * an image written with exit 0 is finite (and not black where the table
 * says "lit").  FIFOs are made at test time in a scratch folder, with no
 * writer, as an attacker would leave them.
 *
 * The other tests reach the same bounds through the library, below the
 * command line: the warp given coordinates far outside any image, the
 * factorization given a view it cannot make, the camera's checks, and the
 * transfer function at the ends of the double range.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "sw_camera.h"
#include "sw_composite.h"
#include "sw_factor.h"
#include "sw_image.h"
#include "sw_imagefile.h"
#include "sw_test.h"
#include "sw_tf.h"
#include "sw_volume.h"

#define CASES "tests/hostile/cases.txt"
#define CASES_DIR "tests/hostile"

static char g_dir[1024];   /* scratch: a copy of tests/hostile and the FIFOs */
static char g_bin[1024];

static double
now_s(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

static char *
slurp(const char *path, size_t *len)
{
  FILE *f = fopen(path, "rb");
  if (f == NULL)
    return NULL;
  size_t cap = 4096, n = 0, got;
  char *buf = malloc(cap);
  assert_non_null(buf);
  while ((got = fread(buf + n, 1, cap - n - 1, f)) > 0) {
    n += got;
    if (cap - n - 1 == 0) {
      cap *= 2;
      buf = realloc(buf, cap);
      assert_non_null(buf);
    }
  }
  fclose(f);
  buf[n] = '\0';
  if (len != NULL)
    *len = n;
  return buf;
}

static void
copy_file(const char *from, const char *to)
{
  size_t n;
  char *b = slurp(from, &n);
  assert_non_null(b);
  sw_test_write_file(to, b, n);
  free(b);
}

static int
setup(void **state)
{
  (void)state;
  const char *bin = getenv("SW_BIN");
  snprintf(g_bin, sizeof g_bin, "%s", bin != NULL && bin[0] != '\0' ? bin : "bin");
  const char *tmp = getenv("TMPDIR");
  snprintf(g_dir, sizeof g_dir, "%s/swhostile-XXXXXX", tmp != NULL && tmp[0] ? tmp : "/tmp");
  if (mkdtemp(g_dir) == NULL)
    return -1;
  DIR *d = opendir(CASES_DIR);
  if (d == NULL)
    return -1;
  struct dirent *e;
  char from[2048], to[2048];
  while ((e = readdir(d)) != NULL) {
    if (e->d_name[0] == '.')
      continue;
    snprintf(from, sizeof from, "%s/%s", CASES_DIR, e->d_name);
    snprintf(to, sizeof to, "%s/%s", g_dir, e->d_name);
    copy_file(from, to);
  }
  closedir(d);
  /* FIFOs nobody writes to: opening one for reading blocks forever. */
  static const char *const fifos[] = { "fifo.raw", "fifo.tf", "fifo.hosts" };
  for (size_t i = 0; i < sizeof fifos / sizeof fifos[0]; i++) {
    snprintf(to, sizeof to, "%s/%s", g_dir, fifos[i]);
    if (mkfifo(to, 0600) != 0)
      return -1;
  }
  snprintf(to, sizeof to, "%s/dir.d", g_dir);
  return mkdir(to, 0700);
}

static int
teardown(void **state)
{
  (void)state;
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
  return system(cmd) == 0 ? 0 : -1;
}

/* s with every "@T" replaced by g_dir and "@D" by data; NULL data means
 * the case needs the real scans and they are absent. */
static int
expand(char *out, size_t cap, const char *s, const char *data)
{
  size_t o = 0;
  for (const char *p = s; *p; p++) {
    const char *rep = NULL;
    if (p[0] == '@' && p[1] == 'T')
      rep = g_dir;
    else if (p[0] == '@' && p[1] == 'D') {
      if (data == NULL)
        return 1;
      rep = data;
    }
    if (rep != NULL) {
      size_t n = strlen(rep);
      assert_true(o + n < cap);
      memcpy(out + o, rep, n);
      o += n;
      p++;
    } else {
      assert_true(o + 1 < cap);
      out[o++] = *p;
    }
  }
  out[o] = '\0';
  return 0;
}

static char *
trim(char *s)
{
  while (*s == ' ' || *s == '\t')
    s++;
  size_t n = strlen(s);
  while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r' || s[n - 1] == '\n'))
    s[--n] = '\0';
  return s;
}

typedef struct outcome {
  int exited, status, sig, timed_out;
  double seconds;
} outcome;

/* Runs "coordinator ARGS" through sh with stdin from /dev/null, stdout and
 * stderr to files, killing it after limit seconds. */
static outcome
run_case(const char *args, double limit, const char *out, const char *err)
{
  char cmd[16384];
  int n = snprintf(cmd, sizeof cmd, "exec '%s/coordinator' %s >'%s' 2>'%s' </dev/null", g_bin,
                   args, out, err);
  assert_true(n > 0 && (size_t)n < sizeof cmd);
  outcome r = { 0, -1, 0, 0, 0.0 };
  double t0 = now_s();
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    setpgid(0, 0);   /* its own group, so a timeout kills any worker it started */
    execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
    _exit(127);
  }
  int st = 0;
  for (;;) {
    pid_t w = waitpid(pid, &st, WNOHANG);
    if (w == pid)
      break;
    assert_true(w == 0);
    if (now_s() - t0 > limit) {
      kill(-pid, SIGKILL);
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      r.timed_out = 1;
      break;
    }
    usleep(5000);
  }
  r.seconds = now_s() - t0;
  if (WIFEXITED(st)) {
    r.exited = 1;
    r.status = WEXITSTATUS(st);
  } else if (WIFSIGNALED(st)) {
    r.sig = WTERMSIG(st);
  }
  return r;
}

/* Checks the PFM at path: every value finite; *max the largest. */
static int
pfm_finite(const char *path, float *max, char *why, size_t cap)
{
  sw_image *img = NULL;
  sw_diag d = { "" };
  /* sw_pfm_read refuses non-finite pixels itself (SW_ERANGE). */
  int err = sw_pfm_read(&img, path, &d);
  if (err != 0) {
    snprintf(why, cap, "%.400s", d.msg);
    return 0;
  }
  size_t n = (size_t)img->width * (size_t)img->height * (size_t)img->channels;
  float m = 0.0f;
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(img->px[i])) {
      snprintf(why, cap, "pixel value %zu is not finite", i);
      sw_image_free(img);
      return 0;
    }
    if (img->px[i] > m)
      m = img->px[i];
  }
  *max = m;
  sw_image_free(img);
  return 1;
}

static void
test_cases(void **state)
{
  (void)state;
  FILE *f = fopen(CASES, "r");
  assert_non_null(f);
  const char *data = sw_test_data_dir();
  /* ASan or UBSan reports become signals, so that no report can pass as an
   * expected exit 1; the output is also searched for one. */
  setenv("ASAN_OPTIONS", "abort_on_error=1:detect_leaks=0", 1);
  setenv("UBSAN_OPTIONS", "halt_on_error=1:abort_on_error=1:print_stacktrace=1", 1);
  double limit = getenv("SW_HOSTILE_TIMEOUT") ? atof(getenv("SW_HOSTILE_TIMEOUT")) : 30.0;
  char line[4096], args[8192], expect[4096], out[1200], err[1200], png[1200];
  snprintf(out, sizeof out, "%s/stdout", g_dir);
  snprintf(err, sizeof err, "%s/stderr", g_dir);
  int ln = 0, ran = 0, skipped = 0, failures = 0;
  double slowest = 0.0;
  while (fgets(line, sizeof line, f) != NULL) {
    ln++;
    char *s = trim(line);
    if (s[0] == '\0' || s[0] == '#')
      continue;
    char *bar1 = strchr(s, '|');
    char *bar2 = bar1 ? strchr(bar1 + 1, '|') : NULL;
    if (bar2 == NULL)
      fail_msg("%s:%d: expected STATUS | EXPECT | ARGUMENTS", CASES, ln);
    *bar1 = *bar2 = '\0';
    int want = atoi(trim(s));
    if (expand(expect, sizeof expect, trim(bar1 + 1), data) != 0 ||
        expand(args, sizeof args, trim(bar2 + 1), data) != 0) {
      skipped++;
      continue;
    }
    /* No image may be left from the case before. */
    char pfm[1200];
    snprintf(pfm, sizeof pfm, "%s/out.pfm", g_dir);
    snprintf(png, sizeof png, "%s/out.png", g_dir);
    remove(pfm);
    remove(png);
    outcome r = run_case(args, limit, out, err);
    ran++;
    if (r.seconds > slowest)
      slowest = r.seconds;
    char *eout = slurp(err, NULL);
    assert_non_null(eout);
    char why[1024] = "";
    if (r.timed_out)
      snprintf(why, sizeof why, "no exit within %.0f s (a hang)", limit);
    else if (!r.exited)
      snprintf(why, sizeof why, "killed by signal %d (%s)", r.sig, strsignal(r.sig));
    else if (strstr(eout, "runtime error") || strstr(eout, "Sanitizer"))
      snprintf(why, sizeof why, "a sanitizer report");
    else if (r.status != want)
      snprintf(why, sizeof why, "exit %d, expected %d", r.status, want);
    else if (want != 0) {
      size_t nl = 0;
      for (const char *p = eout; *p; p++)
        nl += *p == '\n';
      if (strstr(eout, expect) == NULL)
        snprintf(why, sizeof why, "stderr lacks \"%.900s\"", expect);
      else if (nl != 1)
        snprintf(why, sizeof why, "%zu lines on stderr, expected one", nl);
      else if (access(pfm, F_OK) == 0 || access(png, F_OK) == 0)
        snprintf(why, sizeof why, "an image was written by a failing run");
    } else if (strcmp(expect, "finite") == 0 || strcmp(expect, "lit") == 0) {
      float max = 0.0f;
      char pw[512];
      if (!pfm_finite(pfm, &max, pw, sizeof pw))
        snprintf(why, sizeof why, "image: %s", pw);
      else if (strcmp(expect, "lit") == 0 && !(max > 0.1f))
        snprintf(why, sizeof why, "image is black (largest value %g)", (double)max);
    } else {
      snprintf(why, sizeof why, "unknown EXPECT \"%.900s\" for status 0", expect);
    }
    if (why[0] != '\0') {
      print_message("%s:%d: %s\n  coordinator %s\n  stderr: %s\n", CASES, ln, why, args, eout);
      failures++;
    }
    free(eout);
  }
  fclose(f);
  print_message("hostile: %d cases run, %d skipped (no data folder), %d failed; slowest %.2f s\n",
                ran, skipped, failures, slowest);
  assert_true(ran >= 40);
  assert_int_equal(failures, 0);
}

/* The warp given coordinates far beyond any image (and NaN): every pixel is
 * empty, and nothing overflows on the way (UBSan checks the conversion). */
static void
test_warp_extreme(void **state)
{
  (void)state;
  enum { W = 4, H = 3 };
  float inter[W * H];
  for (int i = 0; i < W * H; i++)
    inter[i] = 1.0f;
  sw_image *img = NULL;
  assert_int_equal(sw_image_create(&img, 8, 8, 1, NULL), 0);
  static const double coef[] = { 1e17, -1e17, 1e300, -1e300, INFINITY, -INFINITY, NAN, 9.3e18 };
  for (size_t c = 0; c < sizeof coef / sizeof coef[0]; c++) {
    sw_factor f;
    memset(&f, 0, sizeof f);
    f.width = W;
    f.height = H;
    /* A zoom of 1e-17 made these: huge steps per pixel, huge offsets. */
    double w[2][3] = { { coef[c], 0.0, coef[c] }, { 0.0, coef[c], -coef[c] } };
    memcpy(f.warp, w, sizeof w);
    for (size_t i = 0; i < 64; i++)
      img->px[i] = -1.0f;
    sw_warp_rows(&f, inter, 1, img, 0, 8);
    for (size_t i = 0; i < 64; i++)
      if (img->px[i] != 0.0f)
        fail_msg("coefficient %g: pixel %zu is %g, expected 0", coef[c], i, (double)img->px[i]);
  }
  /* And in range the warp is what it was: the centre of intermediate pixel
   * (1, 1) seen by final pixel (0, 0). */
  sw_factor f;
  memset(&f, 0, sizeof f);
  f.width = W;
  f.height = H;
  double w[2][3] = { { 0.0, 0.0, 1.0 }, { 0.0, 0.0, 1.0 } };
  memcpy(f.warp, w, sizeof w);
  sw_warp_rows(&f, inter, 1, img, 0, 1);
  assert_true(img->px[0] == 1.0f);
  sw_image_free(img);
}

/* The camera refuses what the command line refuses, for every caller. */
static void
test_camera_bounds(void **state)
{
  (void)state;
  size_t dims[3] = { 8, 8, 8 };
  double sp[3] = { 1, 1, 1 };
  sw_camera cam;
  sw_diag d;
  static const double bad_zoom[] = { 1e-17, 1e-20, 1e-100, 0.0009, 1001, 0, -1, NAN, INFINITY };
  for (size_t i = 0; i < sizeof bad_zoom / sizeof bad_zoom[0]; i++) {
    sw_view v = { 0, 0, 16, 16, bad_zoom[i] };
    assert_true(sw_camera_setup(&cam, &v, dims, sp, &d) < 0);
    assert_non_null(strstr(d.msg, "zoom"));
  }
  sw_view v = { 0, 0, 16, 16, SW_VIEW_ZOOM_MIN };
  assert_int_equal(sw_camera_setup(&cam, &v, dims, sp, &d), 0);
  v.zoom = SW_VIEW_ZOOM_MAX;
  assert_int_equal(sw_camera_setup(&cam, &v, dims, sp, &d), 0);
  v.width = SW_VIEW_MAX_SIDE + 1;
  assert_int_equal(sw_camera_setup(&cam, &v, dims, sp, &d), SW_EINVAL);
  v.width = 16;
  static const double bad_sp[][3] = {
    { 1e-320, 1, 1 }, { 1e-30, 1, 1e30 }, { 0, 1, 1 }, { -1, 1, 1 }, { NAN, 1, 1 },
    { INFINITY, 1, 1 }, { 1, 1, 101 }, { 1e-7, 1e-7, 1e-7 }, { 2e6, 2e6, 2e6 },
  };
  for (size_t i = 0; i < sizeof bad_sp / sizeof bad_sp[0]; i++) {
    assert_int_equal(sw_spacing_check(bad_sp[i], &d), SW_ERANGE);
    assert_int_equal(sw_camera_setup(&cam, &v, dims, bad_sp[i], &d), SW_ERANGE);
    assert_non_null(strstr(d.msg, "spacing"));
  }
  static const double ok_sp[][3] = { { 1, 1, 2 }, { 1, 1, 100 }, { 1e-6, 1e-6, 1e-4 },
                                     { 1e6, 1e6, 1e6 }, { 3.2, 3.2, 1.5 } };
  for (size_t i = 0; i < sizeof ok_sp / sizeof ok_sp[0]; i++)
    assert_int_equal(sw_spacing_check(ok_sp[i], &d), 0);
}

/* The factorization checks the intermediate image's size as a double,
 * before it becomes an int (factor.c:45 made -2147483645 rows). */
static void
test_factor_bounds(void **state)
{
  (void)state;
  size_t dims[3] = { 200, 200, 200 };
  double sp[3] = { 1, 1, 100 };
  sw_view v = { 90, 44, 8, 8, 1 };
  sw_camera cam;
  sw_diag d;
  assert_int_equal(sw_camera_setup(&cam, &v, dims, sp, &d), 0);
  sw_factor f;
  assert_int_equal(sw_factor_view(&f, &cam, dims, sp, 8.0, &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "intermediate image"));
  assert_int_equal(sw_factor_view(&f, &cam, dims, sp, 17.0, &d), SW_ERANGE);
  /* In range it is what it was. */
  assert_int_equal(sw_factor_view(&f, &cam, dims, sp, 1.0, &d), 0);
  assert_true(f.width > 0 && f.height > 0);
  assert_true((double)f.width * f.height <= SW_FACTOR_MAX_PIXELS);
}

/* A transfer function from -1e308 to 1e308 means alpha 0.5 at 0, as one
 * from -1e300 to 1e300 does; its span overflowed to inf (alpha 0). */
static void
test_tf_extreme(void **state)
{
  (void)state;
  static const char *const texts[] = {
    "-1e300 0 0\n1e300 1 1\n",
    "-1e308 0 0\n1e308 1 1\n",
    "-1.7976931348623157e308 0 0\n1.7976931348623157e308 1 1\n",
  };
  for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
    sw_tf *tf = NULL;
    sw_diag d;
    assert_int_equal(sw_tf_parse(&tf, texts[i], strlen(texts[i]), "t", &d), 0);
    double a, c;
    sw_tf_eval(tf, 0.0, &a, &c);
    if (!(fabs(a - 0.5) < 1e-12 && fabs(c - 0.5) < 1e-12))
      fail_msg("%s: alpha %g, gray %g at 0; expected 0.5", texts[i], a, c);
    sw_tf_eval(tf, 255.0, &a, NULL);
    assert_true(isfinite(a) && a >= 0.5 && a <= 0.5 + 1e-12);
    assert_true(sw_tf_max_alpha(tf, 0.0, 255.0) >= 0.5);
    sw_tf_free(tf);
  }
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_warp_extreme),
    cmocka_unit_test(test_camera_bounds),
    cmocka_unit_test(test_factor_bounds),
    cmocka_unit_test(test_tf_extreme),
    cmocka_unit_test_setup_teardown(test_cases, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
