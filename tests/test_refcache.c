/* test_refcache.c: the reference-image cache of `coordinator bench`.
 *
 * The cache lives in coordinator/ and the test binaries link only
 * libshearwarp, so this suite compiles coordinator/refcache.c in directly.
 * It checks that the key changes with every input that determines a
 * reference and with nothing else, that entries round-trip bit for bit, and
 * that a missing, truncated, altered or mislabelled entry is recomputed
 * rather than trusted.  tests/test_cli.c covers the same through the binary.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "refcache.h"

/* A fresh folder under $TMPDIR; rm_dir removes it and what it holds. */
static char *
make_dir(void)
{
  const char *tmp = getenv("TMPDIR");
  char *buf = malloc(4096);
  assert_non_null(buf);
  snprintf(buf, 4096, "%s/swrefcache-XXXXXX", tmp != NULL && tmp[0] ? tmp : "/tmp");
  assert_non_null(mkdtemp(buf));
  return buf;
}

static void
rm_dir(char *dir)
{
  DIR *d = opendir(dir);
  if (d != NULL) {
    struct dirent *e;
    char p[8192];
    while ((e = readdir(d)) != NULL) {
      if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
        continue;
      snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
      struct stat st;
      if (stat(p, &st) == 0 && S_ISDIR(st.st_mode))
        rm_dir(strcpy(malloc(strlen(p) + 1), p));
      else
        remove(p);
    }
    closedir(d);
  }
  rmdir(dir);
  free(dir);
}

static sw_volume *
small_volume(void)
{
  sw_volume *vol = NULL;
  assert_int_equal(sw_volume_phantom(&vol, 12, NULL), 0);
  return vol;
}

static sw_tf *
small_tf(const sw_volume *vol)
{
  sw_tf *tf = NULL;
  assert_int_equal(sw_tf_preset(&tf, "ramp", vol->vmin, vol->vmax, NULL), 0);
  return tf;
}

static sw_refkey
key_of(const sw_volume *vol, const sw_tf *tf, const sw_raycast_opts *ro, const sw_view *v)
{
  sw_refhash h;
  sw_refkey k;
  sw_refkey_scene(&h, vol, tf, ro);
  sw_refkey_view(&k, &h, v);
  return k;
}

static int
key_eq(sw_refkey a, sw_refkey b)
{
  return a.hi == b.hi && a.lo == b.lo;
}

static void
test_hash_chunking(void **state)
{
  (void)state;
  unsigned char buf[1000];
  for (size_t i = 0; i < sizeof buf; i++)
    buf[i] = (unsigned char)(i * 131 + 7);
  sw_refhash whole, parts;
  sw_refkey a, b;
  sw_refhash_init(&whole);
  sw_refhash_bytes(&whole, buf, sizeof buf);
  sw_refhash_final(&whole, &a);
  /* Any split of the same bytes gives the same key, in both lanes. */
  static const size_t cuts[][3] = { { 1, 2, 3 }, { 7, 8, 9 }, { 13, 500, 999 }, { 0, 0, 1000 } };
  for (size_t c = 0; c < sizeof cuts / sizeof cuts[0]; c++) {
    sw_refhash_init(&parts);
    size_t at = 0;
    for (int p = 0; p < 3; p++) {
      sw_refhash_bytes(&parts, buf + at, cuts[c][p] - at);
      at = cuts[c][p];
    }
    sw_refhash_bytes(&parts, buf + at, sizeof buf - at);
    sw_refhash_final(&parts, &b);
    assert_true(key_eq(a, b));
  }
  /* One bit anywhere changes both halves; so does the length. */
  for (size_t i = 0; i < sizeof buf; i += 97) {
    buf[i] ^= 0x10;
    sw_refhash_init(&parts);
    sw_refhash_bytes(&parts, buf, sizeof buf);
    sw_refhash_final(&parts, &b);
    assert_true(a.hi != b.hi && a.lo != b.lo);
    buf[i] ^= 0x10;
  }
  sw_refhash_init(&parts);
  sw_refhash_bytes(&parts, buf, sizeof buf - 1);
  sw_refhash_final(&parts, &b);
  assert_false(key_eq(a, b));
  /* -0 and 0 are the same value. */
  sw_refhash_init(&whole);
  sw_refhash_double(&whole, 0.0);
  sw_refhash_final(&whole, &a);
  sw_refhash_init(&parts);
  sw_refhash_double(&parts, -0.0);
  sw_refhash_final(&parts, &b);
  assert_true(key_eq(a, b));
  char hex[33];
  sw_refkey_hex(&a, hex);
  assert_int_equal(strlen(hex), 32);
  assert_int_equal(strspn(hex, "0123456789abcdef"), 32);
}

static void
test_key_inputs(void **state)
{
  (void)state;
  sw_volume *vol = small_volume();
  sw_tf *tf = small_tf(vol);
  sw_raycast_opts ro = { 0.0, 0.0, 0, 0, 0 };
  sw_view v = { 30.0, 20.0, 16, 12, 1.0 };
  sw_refkey base = key_of(vol, tf, &ro, &v);
  assert_true(key_eq(base, key_of(vol, tf, &ro, &v)));

  /* The thread count does not change the image, so not the key. */
  sw_raycast_opts ro2 = ro;
  ro2.threads = 3;
  assert_true(key_eq(base, key_of(vol, tf, &ro2, &v)));

  /* Each of these does. */
  ro2 = ro;
  ro2.shade = 1;
  assert_false(key_eq(base, key_of(vol, tf, &ro2, &v)));
  ro2 = ro;
  ro2.step = 0.25;
  assert_false(key_eq(base, key_of(vol, tf, &ro2, &v)));
  ro2 = ro;
  ro2.stop_alpha = 0.99;
  assert_false(key_eq(base, key_of(vol, tf, &ro2, &v)));

  sw_view v2 = v;
  v2.azimuth += 1e-9;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v2)));
  v2 = v;
  v2.elevation = -20.0;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v2)));
  v2 = v;
  v2.width = 12;
  v2.height = 16;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v2)));
  v2 = v;
  v2.zoom = 1.5;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v2)));

  unsigned char *vox = vol->data;
  vox[vol->nvoxels / 2] ^= 1;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  vox[vol->nvoxels / 2] ^= 1;
  assert_true(key_eq(base, key_of(vol, tf, &ro, &v)));
  vol->spacing[2] = 2.0;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  vol->spacing[2] = 1.0;
  /* The same bytes in another shape, or read as another type. */
  vol->dims[0] = 24;
  vol->dims[1] = 6;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  vol->dims[0] = vol->dims[1] = 12;
  sw_volume v16 = *vol;
  v16.type = SW_TYPE_INT16;
  v16.nvoxels = vol->nvoxels / 2;
  assert_false(key_eq(base, key_of(&v16, tf, &ro, &v)));

  tf->alpha[tf->npoints - 1] *= 0.5;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  tf->alpha[tf->npoints - 1] *= 2.0;
  tf->color[0] += 0.125;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  tf->color[0] -= 0.125;
  tf->value[1] += 1.0;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  tf->value[1] -= 1.0;
  tf->npoints--;
  assert_false(key_eq(base, key_of(vol, tf, &ro, &v)));
  tf->npoints++;
  assert_true(key_eq(base, key_of(vol, tf, &ro, &v)));

  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_default_dir(void **state)
{
  (void)state;
  char buf[4096];
  char *saved[3];
  const char *names[3] = { "SHEARWARP_CACHE", "XDG_CACHE_HOME", "HOME" };
  for (int i = 0; i < 3; i++) {
    const char *v = getenv(names[i]);
    saved[i] = v != NULL ? strcpy(malloc(strlen(v) + 1), v) : NULL;
  }
  setenv("SHEARWARP_CACHE", "/x/cache", 1);
  setenv("XDG_CACHE_HOME", "/x/xdg", 1);
  setenv("HOME", "/x/home", 1);
  sw_refcache_default_dir(buf, sizeof buf);
  assert_string_equal(buf, "/x/cache");
  unsetenv("SHEARWARP_CACHE");
  sw_refcache_default_dir(buf, sizeof buf);
  assert_string_equal(buf, "/x/xdg/shearwarp");
  setenv("XDG_CACHE_HOME", "relative", 1);   /* ignored, as the XDG spec says */
  sw_refcache_default_dir(buf, sizeof buf);
  assert_string_equal(buf, "/x/home/.cache/shearwarp");
  unsetenv("XDG_CACHE_HOME");
  unsetenv("HOME");
  sw_refcache_default_dir(buf, sizeof buf);
  assert_string_equal(buf, "build/refcache");
  for (int i = 0; i < 3; i++) {
    if (saved[i] != NULL)
      setenv(names[i], saved[i], 1);
    free(saved[i]);
  }
}

static void
test_store_load(void **state)
{
  (void)state;
  char *dir = make_dir();
  char sub[4200];
  snprintf(sub, sizeof sub, "%s/a/b", dir);   /* created on the way */
  sw_image *img = NULL, *back = NULL;
  assert_int_equal(sw_image_create(&img, 5, 3, 3, NULL), 0);
  for (int i = 0; i < 45; i++)
    img->px[i] = (float)i / 45.0f + 1e-7f;
  sw_refkey k = { 0x0123456789abcdefull, 0xfedcba9876543210ull };
  sw_refcache_meta m = { 12.5, 2 }, m2 = { 0, 0 };
  assert_int_equal(sw_refcache_load(sub, &k, 5, 3, 3, &back, &m2, NULL), SW_ENOTFOUND);
  assert_int_equal(sw_refcache_store(sub, &k, img, &m, NULL), 0);
  assert_int_equal(sw_refcache_load(sub, &k, 5, 3, 3, &back, &m2, NULL), 0);
  assert_memory_equal(back->px, img->px, 45 * sizeof(float));
  assert_true(m2.ms == 12.5 && m2.threads == 2);
  sw_image_free(back);
  back = NULL;
  /* Asked for another size or channel count: not this entry. */
  assert_int_not_equal(sw_refcache_load(sub, &k, 3, 5, 3, &back, NULL, NULL), 0);
  assert_int_not_equal(sw_refcache_load(sub, &k, 5, 3, 1, &back, NULL, NULL), 0);
  assert_null(back);
  /* Another key is a miss. */
  sw_refkey k2 = { k.hi, k.lo ^ 1 };
  assert_int_equal(sw_refcache_load(sub, &k2, 5, 3, 3, &back, NULL, NULL), SW_ENOTFOUND);
  /* No temporary files are left behind. */
  DIR *d = opendir(sub);
  assert_non_null(d);
  struct dirent *e;
  int files = 0;
  while ((e = readdir(d)) != NULL)
    if (e->d_name[0] != '.')
      files++;
    else
      assert_true(strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0);
  closedir(d);
  assert_int_equal(files, 2);
  /* A folder that cannot be made is an error, not a crash. */
  char bad[4300];
  snprintf(bad, sizeof bad, "%s/a/b/%s", dir, "0123456789abcdeffedcba9876543210.pfm/x");
  assert_int_not_equal(sw_refcache_store(bad, &k, img, &m, NULL), 0);
  sw_image_free(img);
  rm_dir(dir);
}

/* Rewrites byte `at` of a file (negative: from the end), or truncates it to
 * `at` bytes when flip is 0. */
static void
damage(const char *path, long at, int flip)
{
  FILE *f = fopen(path, "r+b");
  assert_non_null(f);
  assert_int_equal(fseek(f, 0, SEEK_END), 0);
  long n = ftell(f);
  fclose(f);
  if (at < 0)
    at += n;
  if (!flip) {
    assert_int_equal(truncate(path, at), 0);
    return;
  }
  f = fopen(path, "r+b");
  assert_int_equal(fseek(f, at, SEEK_SET), 0);
  int c = fgetc(f);
  assert_int_equal(fseek(f, at, SEEK_SET), 0);
  fputc(c ^ flip, f);
  fclose(f);
}

static void
test_get_and_corruption(void **state)
{
  (void)state;
  char *dir = make_dir();
  sw_volume *vol = small_volume();
  sw_tf *tf = small_tf(vol);
  sw_raycast_opts ro = { 0.0, 0.0, 0, 1, 0 };
  sw_view v = { 30.0, 20.0, 16, 12, 1.0 };
  sw_refhash scene;
  sw_refkey_scene(&scene, vol, tf, &ro);
  sw_refcache c = { dir, 0, 0, 0.0, 0 };
  sw_image *img = NULL, *direct = NULL;
  int cached = -1;
  sw_refcache_meta meta;
  assert_int_equal(sw_raycast_render(&direct, vol, tf, &v, &ro, NULL), 0);
  size_t bytes = 16 * 12 * sizeof(float);

  assert_int_equal(sw_refcache_get(&c, &scene, vol, tf, &v, &ro, &img, &cached, &meta, NULL), 0);
  assert_int_equal(cached, 0);
  assert_int_equal(c.computed, 1);
  assert_true(meta.ms >= 0 && meta.threads == 1);
  assert_memory_equal(img->px, direct->px, bytes);
  assert_int_equal(sw_refcache_get(&c, &scene, vol, tf, &v, &ro, &img, &cached, &meta, NULL), 0);
  assert_int_equal(cached, 1);
  assert_int_equal(c.cached, 1);
  assert_memory_equal(img->px, direct->px, bytes);

  sw_refkey k;
  sw_refkey_view(&k, &scene, &v);
  char pfm[4096], txt[4096];
  sw_refcache_path(pfm, sizeof pfm, dir, &k);
  snprintf(txt, sizeof txt, "%.*s.txt", (int)(strlen(pfm) - 4), pfm);
  /* Each damage is noticed, recomputed and repaired. */
  for (int kind = 0; kind < 5; kind++) {
    switch (kind) {
    case 0: damage(pfm, 40, 0); break;             /* truncated image */
    case 1: damage(pfm, -5, 0x40); break;          /* a flipped pixel bit */
    case 2: damage(pfm, 0, 0); break;              /* empty image */
    case 3: damage(txt, 26, 0x01); break;          /* record of another key */
    case 4: assert_int_equal(remove(txt), 0); break;   /* no record */
    }
    int before = c.computed;
    assert_int_equal(sw_refcache_get(&c, &scene, vol, tf, &v, &ro, &img, &cached, NULL, NULL), 0);
    assert_int_equal(cached, 0);
    assert_int_equal(c.computed, before + 1);
    assert_memory_equal(img->px, direct->px, bytes);
    assert_int_equal(sw_refcache_get(&c, &scene, vol, tf, &v, &ro, &img, &cached, NULL, NULL), 0);
    assert_int_equal(cached, 1);
  }

  /* A cache that cannot be written costs speed only. */
  char bad[4200];
  snprintf(bad, sizeof bad, "%s/x", pfm);
  sw_refcache c2 = { bad, 0, 0, 0.0, 0 };
  for (int i = 0; i < 2; i++) {
    assert_int_equal(sw_refcache_get(&c2, &scene, vol, tf, &v, &ro, &img, &cached, NULL, NULL), 0);
    assert_int_equal(cached, 0);
    assert_memory_equal(img->px, direct->px, bytes);
  }
  assert_int_equal(c2.store_failed, 1);
  assert_int_equal(c2.computed, 2);

  sw_image_free(img);
  sw_image_free(direct);
  sw_tf_free(tf);
  sw_volume_free(vol);
  rm_dir(dir);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_hash_chunking),
    cmocka_unit_test(test_key_inputs),
    cmocka_unit_test(test_default_dir),
    cmocka_unit_test(test_store_load),
    cmocka_unit_test(test_get_and_corruption),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
