/* refcache.c: reference images cached on disk by a hash of their scene.
 *
 * An entry is two files in the cache folder: KEY.pfm, the image, and
 * KEY.txt, a few lines naming the format version, the key, the image size,
 * a checksum of the pixels and the time the reference took.  Both are
 * written under temporary names and renamed, the image first, so an entry is
 * only complete once its record is in place; anything that does not check
 * out is recomputed and overwritten.
 */
#include "sw_file.h"
#include "sw_orient.h"
#include "refcache.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sw_pfm.h"
#include "sw_renderer.h"
#include "sw_now.h"

#define SW__FNV_OFFSET 0xcbf29ce484222325ull
#define SW__FNV_PRIME 0x100000001b3ull
#define SW__MIX_P1 0x9e3779b185ebca87ull
#define SW__MIX_P2 0xc2b2ae3d27d4eb4full
#define SW__MIX_SEED 0x27d4eb2f165667c5ull

static uint64_t
sw__rotl(uint64_t x, int r)
{
  return (x << r) | (x >> (64 - r));
}

/* splitmix64's finaliser: every input bit reaches every output bit. */
static uint64_t
sw__avalanche(uint64_t x)
{
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebull;
  x ^= x >> 31;
  return x;
}

static void
sw__mix_word(sw_refhash *h, uint64_t w)
{
  h->mix = sw__rotl(h->mix ^ (w * SW__MIX_P1), 31) * SW__MIX_P2;
}

void
sw_refhash_init(sw_refhash *h)
{
  h->fnv = SW__FNV_OFFSET;
  h->mix = SW__MIX_SEED;
  h->word = 0;
  h->nword = 0;
  h->total = 0;
}

void
sw_refhash_bytes(sw_refhash *h, const void *data, size_t len)
{
  const unsigned char *p = data;
  uint64_t fnv = h->fnv;
  for (size_t i = 0; i < len; i++) {
    fnv ^= p[i];
    fnv *= SW__FNV_PRIME;
  }
  h->fnv = fnv;
  h->total += len;
  /* The word lane takes little-endian 8-byte words, gathering across calls. */
  size_t i = 0;
  while (i < len && h->nword != 0) {
    h->word |= (uint64_t)p[i++] << (8 * h->nword);
    if (++h->nword == 8) {
      sw__mix_word(h, h->word);
      h->word = 0;
      h->nword = 0;
    }
  }
  for (; i + 8 <= len; i += 8) {
    uint64_t w = 0;
    for (int b = 7; b >= 0; b--)
      w = (w << 8) | p[i + (size_t)b];
    sw__mix_word(h, w);
  }
  for (; i < len; i++)
    h->word |= (uint64_t)p[i] << (8 * h->nword++);
}

void
sw_refhash_u64(sw_refhash *h, uint64_t v)
{
  unsigned char b[8];
  for (int i = 0; i < 8; i++)
    b[i] = (unsigned char)(v >> (8 * i));
  sw_refhash_bytes(h, b, sizeof b);
}

void
sw_refhash_double(sw_refhash *h, double v)
{
  if (v == 0.0)
    v = 0.0;
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  sw_refhash_u64(h, u);
}

void
sw_refhash_final(const sw_refhash *h, sw_refkey *key)
{
  uint64_t mix = h->mix;
  if (h->nword != 0)
    mix = sw__rotl(mix ^ (h->word * SW__MIX_P1), 31) * SW__MIX_P2;
  key->hi = sw__avalanche(h->fnv ^ sw__rotl(h->total, 32));
  key->lo = sw__avalanche(mix + h->total * SW__MIX_P1);
}

void
sw_refkey_scene(sw_refhash *h, const sw_volume *vol, const sw_tf *tf,
                const sw_raycast_opts *ropts)
{
  static const char tag[] = "shearwarp-refcache";
  sw_refhash_init(h);
  sw_refhash_bytes(h, tag, sizeof tag);
  sw_refhash_u64(h, SW_REFCACHE_VERSION);
  for (int a = 0; a < 3; a++)
    sw_refhash_u64(h, vol->dims[a]);
  for (int a = 0; a < 3; a++)
    sw_refhash_double(h, vol->spacing[a]);
  sw_refhash_u64(h, (uint64_t)vol->type);
  /* The patient frame turns the camera; an unrotated scene's key is as it was. */
  if (sw_orient_rotated(vol)) {
    double rot[3][3];
    sw_orient_rotation(vol, rot);
    sw_refhash_u64(h, 0x726f74u);
    for (int i = 0; i < 9; i++)
      sw_refhash_double(h, rot[i / 3][i % 3]);
  }
  if (vol->cropped) {
    sw_refhash_u64(h, 0x63726f70u);
    for (int a = 0; a < 3; a++)
      sw_refhash_double(h, vol->crop_centre[a]);
    sw_refhash_double(h, vol->crop_diag);
  }
  if (vol->nclip > 0) {   /* clip planes: an unclipped scene's key is as it was */
    sw_refhash_u64(h, 0x636c6970u);
    sw_refhash_u64(h, (uint64_t)vol->nclip);
    for (int i = 0; i < vol->nclip; i++)
      for (int c = 0; c < 4; c++)
        sw_refhash_double(h, vol->clip[i][c]);
  }
  size_t bytes = vol->nvoxels * sw_scalar_size(vol->type);
  sw_refhash_u64(h, bytes);
  sw_refhash_bytes(h, vol->data, bytes);
  sw_refhash_u64(h, (uint64_t)tf->channels);
  sw_refhash_u64(h, tf->npoints);
  for (size_t i = 0; i < tf->npoints; i++) {
    sw_refhash_double(h, tf->value[i]);
    sw_refhash_double(h, tf->alpha[i]);
    for (int c = 0; c < tf->channels; c++)
      sw_refhash_double(h, tf->color[i * (size_t)tf->channels + (size_t)c]);
  }
  sw_refhash_u64(h, ropts->shade ? 1 : 0);
  sw_refhash_double(h, ropts->step);
  sw_refhash_double(h, ropts->stop_alpha);
  /* A projection is another image; a composite's key is as it was. */
  if (ropts->mode != 0) {
    sw_refhash_u64(h, 0x6d6f6465u);
    sw_refhash_u64(h, (uint64_t)ropts->mode);
  }
}

void
sw_refkey_view(sw_refkey *key, const sw_refhash *scene, const sw_view *view)
{
  sw_refhash h = *scene;
  sw_refhash_double(&h, view->azimuth);
  sw_refhash_double(&h, view->elevation);
  sw_refhash_u64(&h, (uint64_t)view->width);
  sw_refhash_u64(&h, (uint64_t)view->height);
  sw_refhash_double(&h, view->zoom);
  sw_refhash_final(&h, key);
}

void
sw_refkey_hex(const sw_refkey *key, char hex[33])
{
  snprintf(hex, 33, "%016" PRIx64 "%016" PRIx64, key->hi, key->lo);
}

void
sw_refcache_default_dir(char *buf, size_t len)
{
  const char *env = getenv("SHEARWARP_CACHE");
  if (env != NULL && env[0] != '\0') {
    snprintf(buf, len, "%s", env);
    return;
  }
  /* The XDG spec says a relative $XDG_CACHE_HOME is to be ignored. */
  env = getenv("XDG_CACHE_HOME");
  if (env != NULL && env[0] == '/') {
    snprintf(buf, len, "%s/shearwarp", env);
    return;
  }
  env = getenv("HOME");
  if (env != NULL && env[0] != '\0') {
    snprintf(buf, len, "%s/.cache/shearwarp", env);
    return;
  }
  snprintf(buf, len, "build/refcache");
}

void
sw_refcache_path(char *buf, size_t len, const char *dir, const sw_refkey *key)
{
  char hex[33];
  sw_refkey_hex(key, hex);
  snprintf(buf, len, "%s/%s.pfm", dir, hex);
}

static void
sw__record_path(char *buf, size_t len, const char *dir, const sw_refkey *key)
{
  char hex[33];
  sw_refkey_hex(key, hex);
  snprintf(buf, len, "%s/%s.txt", dir, hex);
}

static uint64_t
sw__pixel_sum(const sw_image *img)
{
  sw_refhash h;
  sw_refkey k;
  sw_refhash_init(&h);
  size_t n = (size_t)img->width * (size_t)img->height * (size_t)img->channels;
  for (size_t i = 0; i < n; i++) {
    uint32_t u;
    memcpy(&u, &img->px[i], sizeof u);
    sw_refhash_u64(&h, u);
  }
  sw_refhash_final(&h, &k);
  return k.hi ^ k.lo;
}

int
sw_refcache_load(const char *dir, const sw_refkey *key, int width, int height,
                 int channels, sw_image **out, sw_refcache_meta *meta,
                 sw_diag *diag)
{
  char path[4096], rec[4096], hex[33], want_hex[33];
  *out = NULL;
  sw_refcache_path(path, sizeof path, dir, key);
  sw__record_path(rec, sizeof rec, dir, key);
  sw_refkey_hex(key, want_hex);
  struct stat st;
  if (stat(path, &st) != 0)
    return SW_ENOTFOUND;   /* absent, or in a folder we cannot reach: no entry */

  FILE *f;
  sw_diag od;
  if (sw_file_open_read(&f, rec, NULL, &od) != 0)
    return sw_diag_set(diag, SW_EIO, "%s: no readable record beside it (%s)", path, od.msg);
  char text[1024];
  size_t n = fread(text, 1, sizeof text - 1, f);
  fclose(f);
  text[n] = '\0';
  int version = 0, w = 0, h = 0, c = 0, threads = 0;
  unsigned long long sum = 0;
  double ms = 0.0;
  hex[0] = '\0';
  if (sscanf(text, "shearwarp-refcache %d\nkey %32s\nsize %d %d %d\nsum %llx\nms %lf\nthreads %d",
             &version, hex, &w, &h, &c, &sum, &ms, &threads) != 8)
    return sw_diag_set(diag, SW_EPARSE, "%s: malformed record", rec);
  if (version != SW_REFCACHE_VERSION || strcmp(hex, want_hex) != 0)
    return sw_diag_set(diag, SW_EPARSE, "%s: record of another version or key", rec);
  if (w != width || h != height || c != channels)
    return sw_diag_set(diag, SW_EPARSE, "%s: record says %dx%dx%d, expected %dx%dx%d", rec,
                       w, h, c, width, height, channels);

  sw_image *img = NULL;
  int err = sw_pfm_read(&img, path, diag);
  if (err)
    return err;
  if (img->width != width || img->height != height || img->channels != channels) {
    sw_image_free(img);
    return sw_diag_set(diag, SW_EPARSE, "%s: image is not %dx%dx%d", path, width, height,
                       channels);
  }
  if (sw__pixel_sum(img) != (uint64_t)sum) {
    sw_image_free(img);
    return sw_diag_set(diag, SW_EPARSE, "%s: pixels do not match their checksum", path);
  }
  if (meta != NULL)
    *meta = (sw_refcache_meta){ ms, threads };
  *out = img;
  return 0;
}

/* mkdir -p. */
static int
sw__mkdirs(const char *dir, sw_diag *diag)
{
  char buf[4096];
  size_t n = strlen(dir);
  if (n == 0 || n >= sizeof buf)
    return sw_diag_set(diag, SW_EINVAL, "cache folder '%s': bad path", dir);
  memcpy(buf, dir, n + 1);
  for (size_t i = 1; i <= n; i++) {
    if (buf[i] != '/' && buf[i] != '\0')
      continue;
    char save = buf[i];
    buf[i] = '\0';
    if (mkdir(buf, 0777) != 0 && errno != EEXIST)
      return sw_diag_set(diag, SW_EIO, "cannot create %s: %s", buf, strerror(errno));
    buf[i] = save;
  }
  struct stat st;
  if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
    return sw_diag_set(diag, SW_EIO, "cache folder %s is not a folder", dir);
  return 0;
}

int
sw_refcache_store(const char *dir, const sw_refkey *key, const sw_image *img,
                  const sw_refcache_meta *meta, sw_diag *diag)
{
  int err = sw__mkdirs(dir, diag);
  if (err)
    return err;
  char path[4096], rec[4096], tmp[4200], hex[33];
  sw_refcache_path(path, sizeof path, dir, key);
  sw__record_path(rec, sizeof rec, dir, key);
  sw_refkey_hex(key, hex);

  /* The image first: an image without its record is not an entry yet. */
  snprintf(tmp, sizeof tmp, "%s/.%s.%ld.pfm.tmp", dir, hex, (long)getpid());
  if ((err = sw_pfm_write(img, tmp, diag)) != 0) {
    remove(tmp);
    return err;
  }
  if (rename(tmp, path) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cannot rename %s to %s: %s", tmp, path, strerror(errno));
    remove(tmp);
    return err;
  }
  snprintf(tmp, sizeof tmp, "%s/.%s.%ld.txt.tmp", dir, hex, (long)getpid());
  FILE *f = fopen(tmp, "w");
  if (f == NULL)
    return sw_diag_set(diag, SW_EIO, "cannot write %s: %s", tmp, strerror(errno));
  fprintf(f, "shearwarp-refcache %d\nkey %s\nsize %d %d %d\nsum %016" PRIx64 "\nms %.3f\nthreads %d\n",
          SW_REFCACHE_VERSION, hex, img->width, img->height, img->channels, sw__pixel_sum(img),
          meta != NULL ? meta->ms : 0.0, meta != NULL ? meta->threads : 0);
  int bad = ferror(f);
  if (fclose(f) != 0 || bad) {
    remove(tmp);
    return sw_diag_set(diag, SW_EIO, "cannot write %s", tmp);
  }
  if (rename(tmp, rec) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cannot rename %s to %s: %s", tmp, rec, strerror(errno));
    remove(tmp);
    return err;
  }
  return 0;
}

int
sw_refcache_get(sw_refcache *c, const sw_refhash *scene, const sw_volume *vol,
                const sw_tf *tf, const sw_view *view, const sw_raycast_opts *ropts,
                sw_image **out, int *was_cached, sw_refcache_meta *meta,
                sw_diag *diag)
{
  sw_refkey key;
  sw_refkey_view(&key, scene, view);
  *was_cached = 0;
  sw_image_free(*out);
  *out = NULL;
  if (c->dir != NULL) {
    sw_diag d = { "" };
    int err = sw_refcache_load(c->dir, &key, view->width, view->height, tf->channels, out,
                               meta, &d);
    if (err == 0) {
      c->cached++;
      *was_cached = 1;
      return 0;
    }
    if (err != SW_ENOTFOUND)
      fprintf(stderr, "reference cache: ignoring %s; recomputing\n", d.msg);
  }

  double t0 = sw_now_ms();
  int err = sw_raycast_render(out, vol, tf, view, ropts, diag);
  if (err)
    return err;
  double ms = sw_now_ms() - t0;
  c->computed++;
  c->compute_ms += ms;
  int threads = ropts->threads;
  if (threads <= 0) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    threads = n > 0 ? (int)n : 1;
  }
  sw_refcache_meta m = { ms, threads };
  if (meta != NULL)
    *meta = m;
  if (c->dir != NULL && !c->store_failed) {
    sw_diag d = { "" };
    if (sw_refcache_store(c->dir, &key, *out, &m, &d) != 0) {
      /* A read-only or full disk costs speed, not correctness. */
      fprintf(stderr, "reference cache: %s; continuing without storing\n", d.msg);
      c->store_failed = 1;
    }
  }
  return 0;
}
