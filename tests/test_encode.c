/* test_encode.c: the encodings byte for byte (encode.c).
 *
 * A hash over every row's runs, codes and gradient codes pins what
 * sw_encoding_build_mt makes, so that a faster build can show it makes the
 * same bytes: fixed hashes for small volumes of each source kind (uint8,
 * int16 and a float volume through the code volume), shaded and not, at
 * depth 1 and 2, built with 1 and 2 threads and in two axis orders with the
 * cache kept across them, as the renderer and bench build them.
 *
 * test_sides reads every column of every side back against the voxel it
 * stands for, and checks the bytes a shaded stored column keeps.
 *
 * SW_ENCODE_HASHES=FILE also writes the hashes of the real scans bench
 * compares with VolPack (cthead, engine, bonsai with ct-bone and ct-skin)
 * to FILE, one line a scene, depth and axis: a change to the build is run
 * before and after and the two files diffed (too slow for every run).
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "sw_classify.h"
#include "sw_test.h"
#include "sw_tf.h"
#include "sw_volume.h"

static uint64_t
fnv(uint64_t h, const void *p, size_t n)
{
  const unsigned char *b = p;
  for (size_t i = 0; i < n; i++)
    h = (h ^ b[i]) * 0x100000001b3ull;
  return h;
}

/* Every row's counts, runs, codes, and gradient codes (not the padding),
 * the columns in the interleaved order every side of a column together
 * (sw_test_row_cols), as the rows stored them before each voxel row was
 * kept once: the pinned hashes are those of that layout, so they hold the
 * new one to reading the same codes through its sides. */
static uint64_t
encoding_hash(const sw_encoding *e)
{
  uint64_t h = 0xcbf29ce484222325ull;
  const size_t cw = 2 * (size_t)e->depth;
  h = fnv(h, &e->nrows, sizeof e->nrows);
  uint16_t *c = malloc(2 * e->n[0] * cw * sizeof *c), *g = malloc(2 * e->n[0] * cw * sizeof *g);
  uint8_t *l = malloc(2 * e->n[0] * cw);
  assert_true(c != NULL && g != NULL && l != NULL);
  for (size_t k = 0; k < e->nrows; k++) {
    const sw_enc_row *r = &e->rows[k];
    uint32_t hd[3] = { r->nruns, r->ncols, r->norm != NULL };
    h = fnv(h, hd, sizeof hd);
    if (r->nruns == 0)
      continue;
    h = fnv(h, r->runs, r->nruns * sizeof *r->runs);
    sw_test_row_cols(r, e->depth, c, r->norm != NULL ? g : NULL, r->norm != NULL ? l : NULL);
    h = fnv(h, c, r->ncols * cw * sizeof *c);
    if (r->norm != NULL) {
      h = fnv(h, g, r->ncols * cw * sizeof *g);
      h = fnv(h, l, r->ncols * cw);
    }
  }
  free(c);
  free(g);
  free(l);
  return h;
}

/* The three axes' hashes, built in `order` with one cache, as the renderer
 * does. */
static void
scene_hashes(const sw_volume *vol, const sw_classifier *c, int depth, int shade, int threads,
             const int order[3], uint64_t out[3])
{
  sw_diag d = { "" };
  sw_encode_cache cache = { 0 };
  for (int o = 0; o < 3; o++) {
    sw_encoding *e = NULL;
    if (sw_encoding_build_mt(&e, vol, c, order[o], depth, shade, threads, &cache, &d) != 0)
      fail_msg("encode: %s", d.msg);
    out[order[o]] = encoding_hash(e);
    sw_encoding_free(e);
  }
  sw_encode_cache_free(&cache);
}

/* Hashes of one volume and function, shade x depth x axis, checked the same
 * over threads and build orders; writes 12 hashes to h. */
static void
volume_hashes(const sw_volume *vol, const sw_tf *tf, uint64_t h[12])
{
  static const int orders[2][3] = { { 0, 1, 2 }, { 2, 0, 1 } };
  sw_diag d = { "" };
  sw_classifier c;
  assert_int_equal(sw_classifier_init(&c, vol, tf, 0, &d), 0);
  for (int shade = 0; shade <= 1; shade++)
    for (int depth = 1; depth <= 2; depth++) {
      uint64_t *want = h + 6 * shade + 3 * (depth - 1);
      scene_hashes(vol, &c, depth, shade, 1, orders[0], want);
      for (int threads = 1; threads <= 2; threads++) {
        uint64_t got[3];
        scene_hashes(vol, &c, depth, shade, threads, orders[threads - 1], got);
        for (int a = 0; a < 3; a++)
          if (got[a] != want[a])
            fail_msg("shade %d depth %d axis %d: %d threads give %016llx, 1 thread %016llx",
                     shade, depth, a, threads, (unsigned long long)got[a],
                     (unsigned long long)want[a]);
      }
    }
  sw_classifier_destroy(&c);
}

static void
check_hashes(const char *name, const uint64_t got[12], const uint64_t want[12])
{
  int bad = 0;
  for (int i = 0; i < 12; i++)
    if (got[i] != want[i]) {
      print_message("  %s: shade %d depth %d axis %d: %016llx, want %016llx\n", name, i / 6,
                    (i / 3) % 2 + 1, i % 3, (unsigned long long)got[i],
                    (unsigned long long)want[i]);
      bad = 1;
    }
  if (bad)
    fail_msg("%s: the encodings changed", name);
}

static sw_tf *
tf_spec(const char *spec, const sw_volume *vol)
{
  sw_diag d = { "" };
  sw_tf *tf = NULL;
  if (sw_tf_from_spec(&tf, spec, vol->vmin, vol->vmax, &d) != 0)
    fail_msg("tf %s: %s", spec, d.msg);
  return tf;
}

/* vol's hashes with transfer function `spec` against want; frees vol. */
static void
expect_volume(const char *name, sw_volume *vol, const char *spec, const uint64_t want[12])
{
  sw_tf *tf = tf_spec(spec, vol);
  uint64_t h[12];
  volume_hashes(vol, tf, h);
  check_hashes(name, h, want);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* uint8 samples that are their own codes. */
static void
test_hash_phantom(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  assert_int_equal(sw_volume_phantom(&vol, 40, &d), 0);
  static const uint64_t want[12] = {
    0x19483752937d8216ull, 0x13fb2d431aa7848bull, 0x7311896d2899d6b4ull,
    0x5e0da1423d7c1420ull, 0xa5b747d15f53fe3eull, 0x5dffc4f2a71e2000ull,
    0x2c1f6e646a352385ull, 0xde7ae51fcc18208eull, 0x6f216e417aa29ae4ull,
    0xc5baf2fe9ee11810ull, 0xa6573b5e5645336cull, 0x088887de5886b0bcull,
  };
  expect_volume("phantom:40 ramp", vol, "ramp", want);
}

/* float samples: the code volume. */
static void
test_hash_float(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  assert_int_equal(sw_volume_create(&vol, 37, 29, 23, SW_TYPE_FLOAT32, &d), 0);
  float *fv = vol->data;
  for (size_t k = 0, i = 0; k < 23; k++)
    for (size_t y = 0; y < 29; y++)
      for (size_t x = 0; x < 37; x++, i++) {
        double dx = (double)x - 18, dy = (double)y - 14, dz = 1.5 * ((double)k - 11);
        fv[i] = (float)(1000.0 - (dx * dx + dy * dy + dz * dz) + (double)((i * 7919u) % 13u));
      }
  vol->spacing[2] = 1.5;
  assert_int_equal(sw_volume_update_range(vol, &d), 0);
  static const uint64_t want[12] = {
    0x5ce90a7e42463ba5ull, 0x5cadae864d678629ull, 0xb5da98c1035a0856ull,
    0x7d1987a5cec72c87ull, 0xc7a2e4c71108dfd8ull, 0x5ce81bf4f6bcf56dull,
    0x9b12d4723c86fc83ull, 0x0588678219cca4aeull, 0x33e0870bf97ac952ull,
    0x46cccefa60a854b0ull, 0xa5d40fc04394acf8ull, 0xe2c9b9c585a38ff3ull,
  };
  expect_volume("float 37x29x23 ramp", vol, "ramp", want);
}

/* A real int16 CT with anisotropic spacing (headsq, 64 x 64 x 93). */
static void
test_hash_headsq(void **state)
{
  (void)state;
  const char *path = sw_test_data_path("headsq.nhdr");
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  if (sw_volume_load(&vol, path, NULL, &d) != 0)
    fail_msg("%s: %s", path, d.msg);
  static const uint64_t want[12] = {
    0xc239395ce4f08472ull, 0xa4f95c7a00a93377ull, 0x0f9a47d2f0a3cfe3ull,
    0x501d4ac3f14f8fb8ull, 0xe0db1a89e4fee858ull, 0x2bf6742850028616ull,
    0x811e1277b27ddb30ull, 0xddb23fdb0a4d5b92ull, 0x68fc40037da7a44cull,
    0xb4685e4218169ae5ull, 0x3502a93db23a29daull, 0xb3b601995a881181ull,
  };
  expect_volume("headsq ct-bone", vol, "ct-bone", want);
}

/* sw_grad_code4 and sw_grad_code8 give sw_grad_code's codes bit for bit: random gradients
 * over the lengths the codes cover and past them, and the edges (zero,
 * negative zero, on an axis, lower half, tiny and huge lengths). */
static void
test_grad_code4(void **state)
{
  (void)state;
  static const float edge[][3] = {
    { 0, 0, 0 }, { -0.0f, 0, -0.0f }, { 1, 0, 0 }, { -1, 0, 0 }, { 0, -1, 0 }, { 0, 0, -1 },
    { 0.5f, -0.5f, -1e-30f }, { 1e-38f, 0, 0 }, { 3e38f, 1e38f, -1e38f }, { -2, 3, -5 },
    { 1e-6f, -1e-6f, 1e-6f }, { 7, 7, -7 },
  };
  static const double scales[] = { 1.0, 0.3125, 1e-6, 1e6 };
  uint64_t rng = 0x9e3779b97f4a7c15ull;
  size_t n = 0;
  for (int sc = 0; sc < 4; sc++)
    for (int it = 0; it < 20000; it++) {
      float g[3][4];
      for (int l = 0; l < 4; l++)
        for (int a = 0; a < 3; a++) {
          if (it < 3) {
            g[a][l] = edge[(size_t)(it * 4 + l) % (sizeof edge / sizeof edge[0])][a];
            continue;
          }
          rng = rng * 6364136223846793005ull + 1442695040888963407ull;
          /* sign, an exponent over 2^-40 .. 2^40, and a mantissa */
          uint32_t r = (uint32_t)(rng >> 32);
          float m = 1.0f + (float)(r & 0xffffu) / 65536.0f;
          float v = ldexpf(m, (int)((r >> 16) % 81) - 40);
          g[a][l] = (r >> 31) ? -v : ((r >> 30) & 1 ? v : (float)((r >> 20) % 5) - 2.0f);
        }
      uint32_t got[4], got8[8];
      sw_grad_code4((const float (*)[4])g, scales[sc], got);
      /* sw_grad_code8 on these four and their mirror images, halved. */
      float g8[3][8];
      for (int a = 0; a < 3; a++)
        for (int l = 0; l < 4; l++) {
          g8[a][l] = g[a][l];
          g8[a][4 + l] = -0.5f * g[a][3 - l];
        }
      sw_grad_code8((const float (*)[8])g8, scales[sc], got8);
      for (int l = 0; l < 8; l++, n++) {
        uint16_t dir;
        uint8_t len;
        sw_grad_code(g8[0][l], g8[1][l], g8[2][l], scales[sc], &dir, &len);
        uint32_t want = (uint32_t)dir | (uint32_t)len << 16;
        if ((l < 4 && got[l] != want) || got8[l] != want)
          fail_msg("(%g, %g, %g) scale %g: %08x and %08x, sw_grad_code %08x", (double)g8[0][l],
                   (double)g8[1][l], (double)g8[2][l], scales[sc], l < 4 ? got[l] : want,
                   got8[l], want);
      }
    }
  assert_true(n == 8 * 20000 * 4);
}

/* The real scans' hashes into $SW_ENCODE_HASHES, for a diff (see the top). */
static void
test_hash_scans(void **state)
{
  (void)state;
  const char *out = getenv("SW_ENCODE_HASHES");
  if (out == NULL || *out == '\0')
    skip();
  FILE *f = fopen(out, "w");
  if (f == NULL)
    fail_msg("cannot write %s", out);
  static const char *scans[] = { "cthead", "engine", "bonsai" };
  static const char *tfs[] = { "ct-bone", "ct-skin" };
  for (size_t s = 0; s < 3; s++) {
    char name[64];
    snprintf(name, sizeof name, "%s.nhdr", scans[s]);
    const char *path = sw_test_data_path(name);
    sw_diag d = { "" };
    sw_volume *vol = NULL;
    if (sw_volume_load(&vol, path, NULL, &d) != 0)
      fail_msg("%s: %s", path, d.msg);
    for (size_t t = 0; t < 2; t++) {
      sw_tf *tf = tf_spec(tfs[t], vol);
      uint64_t h[12];
      volume_hashes(vol, tf, h);
      for (int i = 0; i < 12; i++)
        fprintf(f, "%s %s shade %d depth %d axis %d %016llx\n", scans[s], tfs[t], i / 6,
                (i / 3) % 2 + 1, i % 3, (unsigned long long)h[i]);
      sw_tf_free(tf);
    }
    sw_volume_free(vol);
  }
  fclose(f);
}

/* Sample idx of vol as a double. */
static double
sample_at(const sw_volume *vol, size_t idx)
{
  switch (vol->type) {
  case SW_TYPE_UINT8: return ((const uint8_t *)vol->data)[idx];
  case SW_TYPE_INT16: return ((const int16_t *)vol->data)[idx];
  case SW_TYPE_UINT16: return ((const uint16_t *)vol->data)[idx];
  default: return ((const float *)vol->data)[idx];
  }
}

/* Every column of every side of every row of e reads its voxel: the code
 * of the sample at (column, row j or j+1, slice k or k+1; the last sample
 * of an axis doubled), and shaded the gradient codes the cache made for
 * it.  Returns the columns checked. */
static size_t
check_sides(const sw_encoding *e, const sw_volume *vol, const sw_classifier *c,
            const sw_encode_cache *cache)
{
  const size_t cw = 2 * (size_t)e->depth, nj = e->n[1];
  const size_t st[3] = { 1, vol->dims[0], vol->dims[0] * vol->dims[1] };
  size_t checked = 0;
  for (size_t row = 0; row < e->nrows; row++) {
    const sw_enc_row *r = &e->rows[row];
    const size_t k = row / nj, j = row % nj;
    assert_true((r->nruns == 0) == (r->ncols == 0));
    size_t colx = 0;
    for (uint32_t ri = 0; ri < r->nruns; ri++) {
      const sw_run *run = &r->runs[ri];
      for (size_t side = 0; side < cw; side++) {
        const size_t ix = sw_enc_side(r, ri, colx, (int)side, e->depth);
        const size_t jr = side & 1 ? (j + 1 < nj ? j + 1 : j) : j, kr = k + side / 2;
        for (size_t x = 0; x <= run->len; x++) {
          const size_t i = run->start + x < e->n[0] ? run->start + x : e->n[0] - 1;
          const size_t at[3] = { i, jr, kr };
          size_t idx = 0;
          for (int a = 0; a < 3; a++) {
            const size_t n = vol->dims[e->perm[a]];
            idx += (at[a] < n ? at[a] : n - 1) * st[e->perm[a]];
          }
          const uint16_t want = sw_classifier_code(c, sample_at(vol, idx));
          if (r->codes[ix + x] != want)
            fail_msg("axis %d depth %d row %zu run %u side %zu column %zu: code %u, voxel %u",
                     e->axis, e->depth, row, ri, side, x, r->codes[ix + x], want);
          if (r->norm != NULL) {
            const uint32_t g = cache->grads[idx];
            assert_true(g & (1u << 24));
            if (r->norm[ix + x] != (uint16_t)g || r->glen[ix + x] != (uint8_t)(g >> 16))
              fail_msg("axis %d depth %d row %zu run %u side %zu column %zu: gradient codes "
                       "%04x %02x, voxel %04x %02x", e->axis, e->depth, row, ri, side, x,
                       r->norm[ix + x], r->glen[ix + x], (unsigned)(uint16_t)g,
                       (unsigned)(uint8_t)(g >> 16));
          }
          checked++;
        }
      }
      colx += run->len + 1;
    }
    assert_int_equal(colx, r->ncols);
  }
  return checked;
}

/* The sides read the voxels (check_sides) on a phantom and headsq, at both
 * depths, shaded and not, built over 1 and 3 threads (unshaded rows whole,
 * without offsets); and shaded at depth
 * 1 each stored column of the phantom keeps at most 7 bytes in the voxel
 * rows, runs and offsets (issue 13: a quarter of the 28 bytes the column
 * once took). */
static void
test_sides(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_volume *vols[2] = { NULL, NULL };
  assert_int_equal(sw_volume_phantom(&vols[0], 48, &d), 0);
  const char *path = sw_test_data_path("headsq.nhdr");
  if (sw_volume_load(&vols[1], path, NULL, &d) != 0)
    fail_msg("%s: %s", path, d.msg);
  static const char *tfs[2] = { "ramp", "ct-bone" };
  for (int v = 0; v < 2; v++) {
    sw_tf *tf = tf_spec(tfs[v], vols[v]);
    sw_classifier c;
    assert_int_equal(sw_classifier_init(&c, vols[v], tf, 0, &d), 0);
    for (int shade = 0; shade <= 1; shade++)
      for (int depth = 1; depth <= 2; depth++)
        for (int threads = 1; threads <= 3; threads += 2) {
          sw_encode_cache cache = { 0 };
          double bytes = 0.0, cols = 0.0;
          for (int axis = 0; axis < 3; axis++) {
            sw_encoding *e = NULL;
            if (sw_encoding_build_mt(&e, vols[v], &c, axis, depth, shade, threads, &cache, &d))
              fail_msg("encode: %s", d.msg);
            assert_true(check_sides(e, vols[v], &c, &cache) >= e->ncols);
            if (!shade) {
              /* Unshaded rows keep their sides whole, with no offsets
               * (the walk's one-pass prefetch reads them so). */
              for (size_t r = 0; r < e->nrows; r++)
                assert_null(e->rows[r].off);
              assert_int_equal(e->vcols, 2 * (size_t)depth * e->ncols);
            }
            bytes += (double)(sw_encoding_bytes(e) - sizeof *e - e->nrows * sizeof *e->rows);
            cols += (double)e->ncols;
            sw_encoding_free(e);
          }
          sw_encode_cache_free(&cache);
          if (shade && depth == 1 && threads == 1) {
            print_message("  %s: %.2f bytes a stored shaded column (voxel rows, runs, offsets)\n",
                          v ? "headsq ct-bone" : "phantom:48 ramp", bytes / cols);
            /* headsq's bone is a thin shell of short runs, whose offsets
             * weigh more (8 bytes a column, measured): the target is the
             * phantom's. */
            assert_true(bytes / cols <= (v ? 9.0 : 7.0));
          }
        }
    sw_classifier_destroy(&c);
    sw_tf_free(tf);
    sw_volume_free(vols[v]);
  }
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_hash_phantom),
    cmocka_unit_test(test_hash_float),
    cmocka_unit_test(test_hash_headsq),
    cmocka_unit_test(test_grad_code4),
    cmocka_unit_test(test_sides),
    cmocka_unit_test(test_hash_scans),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
