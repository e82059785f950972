/* test_cli.c: bin/coordinator as a user runs it.
 *
 * Runs $SW_BIN/coordinator (default bin/, as tests/run.sh sets it) through
 * the shell and checks exit statuses, messages, the files `render` writes,
 * and `bench`: its JSON lines, its reference cache (a second run finds every
 * reference, a truncated entry is recomputed) and the sweep's CSV and plot.
 * Volumes and images are tiny so the suite takes a few seconds.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static char g_dir[1024];   /* this run's scratch folder */
static char g_bin[1024];

typedef struct run_result {
  int status;
  char *out, *err;
} run_result;

static char *
slurp(const char *path, size_t *len)
{
  FILE *f = fopen(path, "rb");
  if (f == NULL)
    return NULL;
  size_t cap = 4096, n = 0;
  char *buf = malloc(cap);
  assert_non_null(buf);
  size_t got;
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

/* Runs "coordinator ARGS" (ARGS are shell words), capturing both streams. */
static run_result
run(const char *fmt, ...)
{
  char args[8192], cmd[16384], out[1200], err[1200];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(args, sizeof args, fmt, ap);
  va_end(ap);
  snprintf(out, sizeof out, "%s/stdout", g_dir);
  snprintf(err, sizeof err, "%s/stderr", g_dir);
  snprintf(cmd, sizeof cmd, "%s/coordinator %s >'%s' 2>'%s' </dev/null", g_bin, args, out, err);
  int st = system(cmd);
  run_result r;
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
  r.out = slurp(out, NULL);
  r.err = slurp(err, NULL);
  assert_non_null(r.out);
  assert_non_null(r.err);
  return r;
}

static void
run_free(run_result *r)
{
  free(r->out);
  free(r->err);
}

static void
expect_status(const run_result *r, int want)
{
  if (r->status != want)
    fail_msg("exit %d, expected %d\nstdout: %s\nstderr: %s", r->status, want, r->out, r->err);
}

static int
file_size(const char *path)
{
  struct stat st;
  return stat(path, &st) == 0 ? (int)st.st_size : -1;
}

/* The number after "key": in a JSON line, or NAN when the key is absent or null. */
static double
json_num(const char *line, const char *key)
{
  char pat[128];
  snprintf(pat, sizeof pat, "\"%s\":", key);
  const char *p = strstr(line, pat);
  if (p == NULL)
    return NAN;
  p += strlen(pat);
  char *end;
  double v = strtod(p, &end);
  return end == p ? NAN : v;
}

static int
group_setup(void **state)
{
  (void)state;
  const char *bin = getenv("SW_BIN");
  snprintf(g_bin, sizeof g_bin, "%s", bin != NULL && bin[0] ? bin : "bin");
  const char *tmp = getenv("TMPDIR");
  snprintf(g_dir, sizeof g_dir, "%s/swcli-XXXXXX", tmp != NULL && tmp[0] ? tmp : "/tmp");
  if (mkdtemp(g_dir) == NULL)
    return -1;
  char path[1200];
  snprintf(path, sizeof path, "%s/coordinator", g_bin);
  if (access(path, X_OK) != 0) {
    fprintf(stderr, "test_cli: %s is not an executable (set SW_BIN)\n", path);
    return -1;
  }
  return 0;
}

static int
group_teardown(void **state)
{
  (void)state;
  char cmd[1300];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
  return system(cmd) == 0 ? 0 : -1;
}

static void
test_usage(void **state)
{
  (void)state;
  run_result r = run("render --help");
  expect_status(&r, 0);
  assert_non_null(strstr(r.out, "usage: coordinator render"));
  run_free(&r);
  r = run("bench --help");
  expect_status(&r, 0);
  assert_non_null(strstr(r.out, "usage: coordinator bench"));
  assert_non_null(strstr(r.out, "--with-volpack"));
  run_free(&r);
  r = run("");
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "usage"));
  run_free(&r);
  r = run("frobnicate");
  expect_status(&r, 2);
  run_free(&r);
  r = run("render --volume phantom:8 --tf ramp --out x.png --no-such-option");
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--no-such-option"));
  run_free(&r);
  r = run("bench --volume phantom:8 --tf ramp --bogus");
  expect_status(&r, 2);
  run_free(&r);
  r = run("bench --volume phantom:8 --tf ramp --views 0");
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--views"));
  run_free(&r);
  r = run("bench --volume phantom:8 --tf ramp --elevations 0,95");
  expect_status(&r, 2);
  run_free(&r);
  r = run("bench --volume phantom:8 --tf ramp --plot x.png");
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--sweep"));
  run_free(&r);
  r = run("bench --tf ramp");
  expect_status(&r, 2);
  run_free(&r);
}

/* The option loop both commands share (coordinator/args.c): the same
 * shared options, messages and statuses in each, --opt=value and --opt value,
 * abbreviations only when they name one option. */
static void
test_shared_options(void **state)
{
  (void)state;
  static const char *const cmds[] = { "render --out %s/s.png", "bench --no-reference --views 1" };
  for (int k = 0; k < 2; k++) {
    char base[1400];
    snprintf(base, sizeof base, cmds[k], g_dir);
    const char *name = k == 0 ? "render" : "bench";
    char want[64];
    run_result r = run("%s --volume phantom:8 --tf ramp --stop-alpha 2", base);
    expect_status(&r, 2);
    snprintf(want, sizeof want, "coordinator %s: --stop-alpha: must be in (0, 1]", name);
    assert_non_null(strstr(r.err, want));
    run_free(&r);
    /* --wor is both --workers and --worker-path. */
    r = run("%s --volume phantom:8 --tf ramp --wor 2", base);
    expect_status(&r, 2);
    assert_non_null(strstr(r.err, "unknown or incomplete option '--wor'"));
    run_free(&r);
    r = run("%s --volume phantom:8 --tf ramp --size", base);
    expect_status(&r, 2);
    assert_non_null(strstr(r.err, "unknown or incomplete option '--size'"));
    run_free(&r);
    r = run("%s --volume phantom:8 --tf ramp stray", base);
    expect_status(&r, 2);
    assert_non_null(strstr(r.err, "unexpected argument 'stray'"));
    run_free(&r);
    r = run("%s --vol=phantom:8 --tf=ramp --size=16x8 --thr 1 --quiet", base);
    expect_status(&r, 0);
    run_free(&r);
  }
}

static void
test_missing_volume(void **state)
{
  (void)state;
  run_result r = run("render --volume %s/no-such-volume.nhdr --tf ramp --out %s/x.png", g_dir,
                     g_dir);
  expect_status(&r, 1);
  assert_non_null(strstr(r.err, "no-such-volume.nhdr"));
  run_free(&r);
  r = run("bench --volume %s/no-such-volume.nhdr --tf ramp --no-reference", g_dir);
  expect_status(&r, 1);
  assert_non_null(strstr(r.err, "no-such-volume.nhdr"));
  run_free(&r);
}

static void
test_render_png(void **state)
{
  (void)state;
  char path[1200];
  snprintf(path, sizeof path, "%s/one.png", g_dir);
  run_result r = run("render --volume phantom:24 --tf ramp --size 32x24 --out %s --quiet", path);
  expect_status(&r, 0);
  run_free(&r);
  size_t n;
  unsigned char *png = (unsigned char *)slurp(path, &n);
  assert_non_null(png);
  assert_true(n > 33);
  static const unsigned char sig[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };
  assert_memory_equal(png, sig, 8);
  assert_memory_equal(png + 12, "IHDR", 4);
  uint32_t w = (uint32_t)png[16] << 24 | (uint32_t)png[17] << 16 | (uint32_t)png[18] << 8 | png[19];
  uint32_t h = (uint32_t)png[20] << 24 | (uint32_t)png[21] << 16 | (uint32_t)png[22] << 8 | png[23];
  assert_int_equal(w, 32);
  assert_int_equal(h, 24);
  free(png);
}

static void
test_render_orbit(void **state)
{
  (void)state;
  char path[1200];
  snprintf(path, sizeof path, "%s/orbit.png", g_dir);
  run_result r = run("render --volume phantom:16 --tf ramp --size 16x16 --orbit 3 --out %s --quiet",
                     path);
  expect_status(&r, 0);
  run_free(&r);
  for (int i = 0; i < 4; i++) {
    snprintf(path, sizeof path, "%s/orbit_%03d.png", g_dir, i);
    if (i < 3)
      assert_true(file_size(path) > 0);
    else
      assert_int_equal(file_size(path), -1);
  }
  snprintf(path, sizeof path, "%s/orbit.png", g_dir);
  assert_int_equal(file_size(path), -1);
}

/* Checks `bench --json` output: `frames` frame lines then one summary;
 * returns the summary line (owned by r). */
static const char *
check_bench_json(const run_result *r, int frames)
{
  static const char *frame_keys[] = {
    "view", "azimuth", "elevation", "width", "height", "axis", "ms", "run_pixels", "samples",
    "composited", "samples_per_s", "run_pixels_per_s", "ert_skipped", "psnr", "rmse", "maxdiff",
  };
  static const char *summary_keys[] = {
    "views", "threads", "classify_ms", "encode_ms", "encode_bytes", "preprocess_ms", "ms_min",
    "ms_median", "ms_max", "samples_per_s", "run_pixels_per_s", "ert_skipped",
    "peak_rss_bytes", "psnr_min", "psnr_median", "maxdiff_max", "ref_cached", "ref_computed",
    "frames_per_axis", "preprocess_view_axis", "preprocess_view_ms", "preprocess_view_cpu_ms",
  };
  int nframe = 0, nsummary = 0;
  const char *summary = NULL;
  for (const char *line = r->out; *line; ) {
    const char *eol = strchr(line, '\n');
    assert_non_null(eol);
    assert_true(line[0] == '{' && eol[-1] == '}');
    char buf[4096];
    size_t len = (size_t)(eol - line);
    assert_true(len < sizeof buf);
    memcpy(buf, line, len);
    buf[len] = '\0';
    if (strstr(buf, "\"type\":\"frame\"") == buf + 1) {
      assert_int_equal(nsummary, 0);
      for (size_t k = 0; k < sizeof frame_keys / sizeof frame_keys[0]; k++) {
        char pat[64];
        snprintf(pat, sizeof pat, "\"%s\":", frame_keys[k]);
        if (strstr(buf, pat) == NULL)
          fail_msg("frame line lacks %s: %s", pat, buf);
      }
      assert_int_equal((int)json_num(buf, "view"), nframe);
      assert_true(json_num(buf, "ms") > 0);
      assert_true(json_num(buf, "psnr") > 20);
      assert_true(json_num(buf, "maxdiff") >= 0 && json_num(buf, "maxdiff") < 1);
      assert_true(json_num(buf, "samples") > 0);
      assert_true(json_num(buf, "samples") <= json_num(buf, "run_pixels"));
      double skip = json_num(buf, "ert_skipped");
      assert_true(skip >= 0 && skip < 1);
      nframe++;
    } else if (strstr(buf, "\"type\":\"summary\"") == buf + 1) {
      for (size_t k = 0; k < sizeof summary_keys / sizeof summary_keys[0]; k++) {
        char pat[64];
        snprintf(pat, sizeof pat, "\"%s\":", summary_keys[k]);
        if (strstr(buf, pat) == NULL)
          fail_msg("summary lacks %s: %s", pat, buf);
      }
      assert_int_equal((int)json_num(buf, "views"), frames);
      assert_true(json_num(buf, "ms_min") > 0);
      assert_true(json_num(buf, "ms_min") <= json_num(buf, "ms_median"));
      assert_true(json_num(buf, "ms_median") <= json_num(buf, "ms_max"));
      assert_true(json_num(buf, "psnr_median") > 20);
      assert_true(json_num(buf, "peak_rss_bytes") > 1e6);
      assert_true(json_num(buf, "preprocess_ms") > 0);
      /* The first view's encoding is part of all the axes' preprocessing. */
      assert_true(json_num(buf, "preprocess_view_ms") > 0);
      assert_true(json_num(buf, "preprocess_view_ms") <= json_num(buf, "preprocess_ms"));
      assert_true(json_num(buf, "preprocess_view_cpu_ms") <= json_num(buf, "preprocess_cpu_ms"));
      double vax = json_num(buf, "preprocess_view_axis");
      assert_true(vax >= 0 && vax <= 2);
      summary = line;
      nsummary++;
    } else {
      fail_msg("unexpected line: %s", buf);
    }
    line = eol + 1;
  }
  assert_int_equal(nframe, frames);
  assert_int_equal(nsummary, 1);
  return summary;
}

static int
count_files(const char *dir, const char *suffix, char *first, size_t len)
{
  DIR *d = opendir(dir);
  assert_non_null(d);
  struct dirent *e;
  int n = 0;
  size_t sl = strlen(suffix);
  while ((e = readdir(d)) != NULL) {
    size_t l = strlen(e->d_name);
    if (e->d_name[0] == '.' || l < sl || strcmp(e->d_name + l - sl, suffix) != 0)
      continue;
    if (n++ == 0 && first != NULL)
      snprintf(first, len, "%s/%s", dir, e->d_name);
  }
  closedir(d);
  return n;
}

static void
test_bench_cache(void **state)
{
  (void)state;
  char cache[1200];
  snprintf(cache, sizeof cache, "%s/cache", g_dir);   /* created by the first run */
  const char *args = "bench --volume phantom:24 --tf ramp --size 32x32 --views 4 --json --cache";

  run_result r = run("%s %s", args, cache);
  expect_status(&r, 0);
  const char *s = check_bench_json(&r, 4);
  assert_int_equal((int)json_num(s, "ref_cached"), 0);
  assert_int_equal((int)json_num(s, "ref_computed"), 4);
  run_free(&r);
  char victim[2048];
  assert_int_equal(count_files(cache, ".pfm", victim, sizeof victim), 4);

  r = run("%s %s", args, cache);
  expect_status(&r, 0);
  s = check_bench_json(&r, 4);
  assert_non_null(strstr(s, "\"ref_cached\":4"));
  assert_non_null(strstr(s, "\"ref_computed\":0"));
  run_free(&r);

  /* A truncated entry is noticed, recomputed and rewritten. */
  assert_int_equal(truncate(victim, file_size(victim) / 2), 0);
  r = run("%s %s", args, cache);
  expect_status(&r, 0);
  s = check_bench_json(&r, 4);
  assert_non_null(strstr(s, "\"ref_cached\":3"));
  assert_non_null(strstr(s, "\"ref_computed\":1"));
  assert_non_null(strstr(r.err, "recomputing"));
  run_free(&r);
  r = run("%s %s", args, cache);
  expect_status(&r, 0);
  s = check_bench_json(&r, 4);
  assert_non_null(strstr(s, "\"ref_cached\":4"));
  run_free(&r);

  /* The cache folder from the environment, when --cache is not given. */
  char cmd[16384];
  snprintf(cmd, sizeof cmd, "SHEARWARP_CACHE='%s' %s/coordinator bench --volume phantom:24 --tf ramp "
           "--size 32x32 --views 4 --json > '%s/env.out' 2>/dev/null", cache, g_bin, g_dir);
  int st = system(cmd);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  char out[1200];
  snprintf(out, sizeof out, "%s/env.out", g_dir);
  char *text = slurp(out, NULL);
  assert_non_null(text);
  assert_non_null(strstr(text, "\"ref_cached\":4"));
  free(text);

  /* The readable table says the same. */
  r = run("bench --volume phantom:24 --tf ramp --size 32x32 --views 4 --cache %s", cache);
  expect_status(&r, 0);
  assert_non_null(strstr(r.out, "reference:      4 cached, 0 computed"));
  assert_non_null(strstr(r.out, "frame time:"));
  assert_non_null(strstr(r.out, "peak RSS"));
  run_free(&r);

  /* Timing only. */
  r = run("bench --volume phantom:24 --tf ramp --size 32x32 --views 2 --json --no-reference "
          "--cache %s/never", g_dir);
  expect_status(&r, 0);
  assert_null(strstr(r.out, "\"psnr\""));
  run_free(&r);
  snprintf(out, sizeof out, "%s/never", g_dir);
  assert_int_equal(file_size(out), -1);
}

static void
test_bench_volpack(void **state)
{
  (void)state;
  char cache[1200];
  snprintf(cache, sizeof cache, "%s/cache", g_dir);
  run_result r = run("bench --volume phantom:24 --tf ramp --size 32x32 --views 4 --json "
                     "--with-volpack --cache %s", cache);
  if (r.status == 2) {
    /* A coordinator built without VolPack says how to get one. */
    assert_non_null(strstr(r.err, "make bench-volpack"));
  } else {
    expect_status(&r, 0);
    assert_non_null(strstr(r.out, "\"vp_ms\":"));
    assert_non_null(strstr(r.out, "\"ratio_ms_median\":"));
  }
  run_free(&r);
}

static void
test_bench_sweep(void **state)
{
  (void)state;
  char csv[1200], plot[1200], svg[1200], gp[1200], stub[1200];
  snprintf(csv, sizeof csv, "%s/sweep.csv", g_dir);
  snprintf(plot, sizeof plot, "%s/sweep.png", g_dir);
  /* The PNG path: through the real gnuplot where there is one, else through
   * a stand-in that writes what gnuplot's pngcairo terminal would (a PNG
   * signature at the script's `set output`), so the driver is tested on
   * every machine whatever is installed. */
  int real_gp = system("command -v gnuplot >/dev/null 2>&1") == 0;
  snprintf(stub, sizeof stub, "%s/gnuplot-stub", g_dir);
  FILE *sf = fopen(stub, "w");
  assert_non_null(sf);
  fputs("#!/bin/sh\n"
        "out=$(sed -n \"s/^set output '\\(.*\\)'\\$/\\1/p\" \"$1\")\n"
        "[ -n \"$out\" ] || exit 1\n"
        "printf '\\211PNG\\r\\n\\032\\n' > \"$out\"\n", sf);
  fclose(sf);
  assert_int_equal(chmod(stub, 0700), 0);
  snprintf(gp, sizeof gp, "%s", real_gp ? "gnuplot" : stub);
  print_message("  the PNG plot through %s\n", real_gp ? "gnuplot" : "a stand-in for gnuplot");
  setenv("SW_GNUPLOT", gp, 1);
  run_result r = run("bench --volume phantom:16 --tf ramp --size 20x20 --views 3 --sweep "
                     "--cache %s/cache --csv %s --plot %s --quiet", g_dir, csv, plot);
  unsetenv("SW_GNUPLOT");
  expect_status(&r, 0);
  run_free(&r);
  char *text = slurp(csv, NULL);
  assert_non_null(text);
  const char *header = "renderer,setting,supersample,substeps,stop_alpha,tf_bins,threads,"
                       "ms_median,psnr_median,psnr_min,maxdiff_median\n";
  assert_memory_equal(text, header, strlen(header));
  int rows = 0, sw_rows = 0;
  for (const char *p = text + strlen(header); *p; p = strchr(p, '\n') + 1) {
    rows++;
    if (strncmp(p, "shearwarp,", 10) == 0) {
      sw_rows++;
      /* ms_median > 0 and PSNR sane. */
      const char *f = p;
      for (int c = 0; c < 7; c++)
        f = strchr(f, ',') + 1;
      double ms = strtod(f, NULL);
      double psnr = strtod(strchr(f, ',') + 1, NULL);
      assert_true(ms > 0);
      assert_true(psnr > 15);
    }
    assert_non_null(strchr(p, '\n'));
  }
  assert_true(sw_rows >= 10);
  assert_true(rows > sw_rows);   /* and the reference's own row */
  free(text);
  size_t plen = 0;
  char *png = slurp(plot, &plen);
  assert_non_null(png);
  assert_true(plen >= 8);
  assert_memory_equal(png, "\x89PNG\r\n\x1a\n", 8);
  free(png);

  /* Without gnuplot, the plot is our own SVG. */
  snprintf(plot, sizeof plot, "%s/nognuplot.png", g_dir);
  snprintf(svg, sizeof svg, "%s/nognuplot.svg", g_dir);
  char cmd[16384];
  snprintf(cmd, sizeof cmd, "SW_GNUPLOT=/nonexistent/gnuplot %s/coordinator bench --volume phantom:16 "
           "--tf ramp --size 20x20 --views 3 --sweep --cache '%s/cache' --csv '%s' --plot '%s' "
           ">/dev/null 2>&1", g_bin, g_dir, csv, plot);
  int st = system(cmd);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  text = slurp(svg, NULL);
  assert_non_null(text);
  assert_non_null(strstr(text, "<svg"));
  assert_non_null(strstr(text, "reference (exact)"));
  assert_non_null(strstr(text, "</svg>"));
  free(text);

  /* A gnuplot that exits 0 but writes nothing (no pngcairo terminal, say)
   * falls back to the SVG too, rather than leaving no plot. */
  remove(svg);
  snprintf(cmd, sizeof cmd, "SW_GNUPLOT=true %s/coordinator bench --volume phantom:16 "
           "--tf ramp --size 20x20 --views 3 --sweep --cache '%s/cache' --csv '%s' --plot '%s' "
           ">/dev/null 2>&1", g_bin, g_dir, csv, plot);
  st = system(cmd);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  text = slurp(svg, NULL);
  assert_non_null(text);
  assert_non_null(strstr(text, "<svg"));
  free(text);
  remove(stub);
}

/* The summary line of bench --json (the last line of stdout). */
static const char *
summary_line(const run_result *r)
{
  const char *s = strstr(r->out, "{\"type\":\"summary\"");
  if (s == NULL)
    fail_msg("no summary line\nstdout: %s\nstderr: %s", r->out, r->err);
  return s;
}

/* Writes an executable shell script. */
static void
write_script(const char *path, const char *text)
{
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  assert_int_equal(chmod(path, 0755), 0);
}

/* Workers that exit at once: the coordinator says so at once (not after
 * the 10 s join timeout), with how they exited and their own words. */
static void
test_workers_exit(void **state)
{
  (void)state;
  char wrapper[1200];
  snprintf(wrapper, sizeof wrapper, "%s/failing-worker", g_dir);
  write_script(wrapper, "#!/bin/sh\necho \"worker: cannot start: no GPU here\" >&2\nexit 3\n");
  double t0 = 0;
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  t0 = ts.tv_sec + ts.tv_nsec * 1e-9;
  run_result r = run("bench --volume phantom:16 --tf ramp --size 16x16 --views 2 --no-reference "
                     "--workers 2 --worker-path '%s'", wrapper);
  clock_gettime(CLOCK_MONOTONIC, &ts);
  double secs = ts.tv_sec + ts.tv_nsec * 1e-9 - t0;
  expect_status(&r, 1);
  assert_true(secs < 5.0);
  assert_non_null(strstr(r.err, "all 2 workers exited before joining"));
  assert_non_null(strstr(r.err, "exited with status 3"));
  assert_non_null(strstr(r.err, "no GPU here"));
  assert_null(strstr(r.err, "within 10000 ms"));
  run_free(&r);
}

/* bench on a cluster says what happened: the counts in the JSON summary,
 * exit 0 when every frame is serial's and the workers rendered. */
/* A cluster frame line's per-frame records (README, "bench with
 * workers"): its times on the run's clock, after the previous frame's
 * image; each worker's planned share (summing to 1), the speed it was
 * planned with, and the rate measured (rate_cost / rate_ms, or null). */
static void
check_frame_records(const char *line, double *t_prev)
{
  double t0 = json_num(line, "t_start_ms"), t1 = json_num(line, "t_end_ms");
  assert_true(t0 >= 0 && t1 > t0 && t1 >= *t_prev);
  *t_prev = t1;
  assert_true(json_num(line, "reissued") >= 0 && json_num(line, "dropped") >= 0);
  const char *w = strstr(line, "\"workers\":[");
  assert_non_null(w);
  double shares = 0.0;
  int n = 0;
  for (const char *o = strstr(w, "{\"name\":"); o != NULL; o = strstr(o + 1, "{\"name\":")) {
    const char *end = strchr(o, '}');
    assert_non_null(end);
    char obj[1024];
    size_t len = (size_t)(end - o + 1);
    assert_true(len < sizeof obj);
    memcpy(obj, o, len);
    obj[len] = '\0';
    double share = json_num(obj, "planned_share"), cost = json_num(obj, "rate_cost");
    double ms = json_num(obj, "rate_ms");
    assert_true(share >= 0 && share <= 1);
    assert_true(json_num(obj, "speed") > 0 && json_num(obj, "general") > 0);
    assert_true(cost >= 0 && ms >= 0);
    if (ms > 0)
      assert_true(fabs(json_num(obj, "rate") - cost / ms) <= 0.01 + 1e-3 * cost / ms);
    else
      assert_non_null(strstr(obj, "\"rate\":null"));
    assert_true(strstr(obj, "\"reissued\":false") != NULL || strstr(obj, "\"reissued\":true") != NULL);
    shares += share;
    n++;
  }
  assert_int_equal(n, 2);
  assert_true(fabs(shares - 1.0) < 1e-4);
}

static void
test_bench_cluster(void **state)
{
  (void)state;
  run_result r = run("bench --volume phantom:32 --tf ramp --size 64x64 --views 6 --no-reference "
                     "--workers 2 --threads 1 --json");
  expect_status(&r, 0);
  const char *s = summary_line(&r);
  double t_prev = 0.0;
  int frames = 0;
  for (const char *l = strstr(r.out, "{\"type\":\"frame\""); l != NULL && l < s;
       l = strstr(l + 1, "{\"type\":\"frame\"")) {
    const char *eol = strchr(l, '\n');
    assert_non_null(eol);
    char line[8192];
    size_t len = (size_t)(eol - l);
    assert_true(len < sizeof line);
    memcpy(line, l, len);
    line[len] = '\0';
    check_frame_records(line, &t_prev);
    frames++;
  }
  assert_int_equal(frames, 6);
  /* The clock the frames' times count from, and where it is on the wall
   * clock (after 2026). */
  assert_true(json_num(s, "clock_t0_ms") > 0);
  assert_true(json_num(s, "clock_t0_unix_ms") > 1.7e12);
  assert_int_equal((int)json_num(s, "frames"), 6);
  assert_int_equal((int)json_num(s, "identical_frames"), 6);
  assert_int_equal((int)json_num(s, "worker_frames"), 6);
  assert_int_equal((int)json_num(s, "serial_fallback_frames"), 0);
  assert_int_equal((int)json_num(s, "dropped"), 0);
  assert_int_equal((int)json_num(s, "warmup_dropped"), 0);
  assert_non_null(strstr(s, "\"ok\":true"));
  run_free(&r);
}

/* Every worker lost in the warm-up frame (killed once it has its first
 * rows, while its slowed FRAME renders): every frame is the coordinator's
 * own, so the images match, but the cluster did not render: the drops are
 * counted, and bench exits 1 saying why. */
static void
test_bench_cluster_not_rendered(void **state)
{
  (void)state;
  char wrapper[1200], text[4096];
  snprintf(wrapper, sizeof wrapper, "%s/dying-worker", g_dir);
  snprintf(text, sizeof text,
           "#!/bin/sh\n"
           "f=\"%s/fifo.$$\"\n"
           "mkfifo \"$f\" || exit 1\n"
           "exec 3<&0\n"
           "'%s/worker' \"$@\" --slow 200 --verbose <&3 2>\"$f\" 3<&- &\n"
           "pid=$!\n"
           "exec 3<&-\n"
           "while read -r line; do case \"$line\" in *ROWS*) kill -9 $pid;; esac; done <\"$f\"\n"
           "rm -f \"$f\"\n"
           "wait $pid\n", g_dir, g_bin);
  write_script(wrapper, text);
  run_result r = run("bench --volume phantom:64 --tf ramp --size 128x128 --views 3 --no-reference "
                     "--workers 2 --threads 1 --json --worker-path '%s'", wrapper);
  expect_status(&r, 1);
  const char *s = summary_line(&r);
  assert_int_equal((int)json_num(s, "warmup_dropped"), 2);
  assert_int_equal((int)json_num(s, "dropped"), 2);
  assert_int_equal((int)json_num(s, "serial_fallback_frames"), 3);
  assert_int_equal((int)json_num(s, "worker_frames"), 0);
  assert_non_null(strstr(s, "\"ok\":false"));
  assert_non_null(strstr(r.err, "the cluster did not render"));
  run_free(&r);
  /* The table says so too. */
  r = run("bench --volume phantom:64 --tf ramp --size 128x128 --views 3 --no-reference "
          "--workers 2 --threads 1 --worker-path '%s'", wrapper);
  expect_status(&r, 1);
  assert_non_null(strstr(r.out, "0 of 3 frames rendered by the workers"));
  assert_non_null(strstr(r.out, "2 workers lost (2 in the warm-up frame"));
  assert_non_null(strstr(r.err, "the cluster did not render"));
  run_free(&r);
}

/* The coordinator stopped for 3 s (SIGSTOP, SIGCONT) in the middle of a
 * bench on 2 workers, default deadlines (1 s) and silence rule (500 ms):
 * their strips and heartbeats wait in its sockets, nobody is dropped. */
static void
test_bench_cluster_sigstop(void **state)
{
  (void)state;
  char cmd[16384];
  snprintf(cmd, sizeof cmd,
           "D='%s'; rm -f \"$D/stopped\"; { '%s/coordinator' bench --volume phantom:64 --tf ramp "
           "--size 128x128 --views 600 --no-reference --workers 2 --threads 1 --json "
           ">\"$D/stop.out\" 2>\"$D/stop.err\" </dev/null & pid=$!; "
           "i=0; until [ \"$(grep -c joined \"$D/stop.err\")\" -ge 2 ] || [ $i -ge 400 ]; do "
           "sleep 0.05; i=$((i+1)); done; sleep 0.3; kill -STOP $pid && touch \"$D/stopped\"; "
           "sleep 3; kill -CONT $pid; wait $pid; }", g_dir, g_bin);
  int st = system(cmd);
  char path[1300];
  snprintf(path, sizeof path, "%s/stopped", g_dir);
  if (access(path, F_OK) != 0)
    fail_msg("the bench ended before the SIGSTOP: make it longer");
  run_result r;
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
  snprintf(path, sizeof path, "%s/stop.out", g_dir);
  r.out = slurp(path, NULL);
  snprintf(path, sizeof path, "%s/stop.err", g_dir);
  r.err = slurp(path, NULL);
  assert_non_null(r.out);
  assert_non_null(r.err);
  expect_status(&r, 0);
  const char *s = summary_line(&r);
  if ((int)json_num(s, "dropped") != 0)
    fail_msg("dropped after the pause:\n%s", r.err);
  assert_int_equal((int)json_num(s, "serial_fallback_frames"), 0);
  assert_int_equal((int)json_num(s, "identical_frames"), 600);
  run_free(&r);
}

/* bench --hosts without --threads (issue 11): the header says each worker
 * picks its threads, not "0 threads each".  A fake ssh runs the command
 * here. */
static void
test_bench_hosts_threads(void **state)
{
  (void)state;
  char ssh[1200], hosts[1200];
  snprintf(ssh, sizeof ssh, "%s/fake-ssh", g_dir);
  snprintf(hosts, sizeof hosts, "%s/hosts", g_dir);
  write_script(ssh, "#!/bin/sh\nfor last; do :; done\neval \"set -- $last\"\nexec \"$@\"\n");
  FILE *fp = fopen(hosts, "w");
  assert_non_null(fp);
  fputs("127.0.0.1\n", fp);
  fclose(fp);
  setenv("SHEARWARP_SSH", ssh, 1);
  run_result r = run("bench --volume phantom:32 --tf ramp --size 64x64 --views 2 --no-reference "
                     "--hosts '%s' --listen 127.0.0.1:0 --remote-worker '%s/worker'", hosts,
                     g_bin);
  unsetenv("SHEARWARP_SSH");
  expect_status(&r, 0);
  assert_non_null(strstr(r.out, "threads: as each worker's CPUs allow"));
  assert_null(strstr(r.out, "0 threads"));
  run_free(&r);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_usage),
    cmocka_unit_test(test_shared_options),
    cmocka_unit_test(test_missing_volume),
    cmocka_unit_test(test_render_png),
    cmocka_unit_test(test_render_orbit),
    cmocka_unit_test(test_bench_cache),
    cmocka_unit_test(test_bench_volpack),
    cmocka_unit_test(test_bench_sweep),
    cmocka_unit_test(test_workers_exit),
    cmocka_unit_test(test_bench_cluster),
    cmocka_unit_test(test_bench_hosts_threads),
    cmocka_unit_test(test_bench_cluster_not_rendered),
    cmocka_unit_test(test_bench_cluster_sigstop),
  };
  return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
