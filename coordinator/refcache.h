/* refcache.h: the reference images of `coordinator bench`, cached on disk.
 *
 * The reference ray caster is slow by design, and a benchmark compares every
 * frame against it, so each reference image is computed once and kept as a
 * PFM file named by a 128-bit hash of everything that determines it: the
 * voxel bytes, dims, type and spacing, every transfer-function point, the
 * view (azimuth, elevation, size, zoom), shading, the reference step and
 * SW_REFCACHE_VERSION.  Beside each image a small text file records its size,
 * a checksum of its pixels and how long it took to compute.
 *
 * Files are written to a temporary name and renamed, so a reader never sees
 * half a file; an entry that is missing, truncated or does not match its
 * checksum is simply recomputed.  Nothing here depends on the rest of the
 * coordinator, so tests/test_refcache.c compiles this file in directly.
 */
#ifndef SW_REFCACHE_H
#define SW_REFCACHE_H

#include <stddef.h>
#include <stdint.h>

#include "sw_camera.h"
#include "sw_error.h"
#include "sw_image.h"
#include "sw_raycast.h"
#include "sw_tf.h"
#include "sw_volume.h"

/* Bump whenever the reference ray caster's output changes, so stale
 * references are never compared against. */
#define SW_REFCACHE_VERSION 1

/* A running two-lane hash: FNV-1a 64 over bytes, and a multiply-rotate mix
 * over 8-byte words; copyable, so one scene state can be extended per view. */
typedef struct sw_refhash {
  uint64_t fnv, mix;
  uint64_t word;     /* bytes of the word being gathered */
  unsigned nword;    /* how many, 0..7 */
  uint64_t total;    /* bytes hashed */
} sw_refhash;

typedef struct sw_refkey {
  uint64_t hi, lo;
} sw_refkey;

void sw_refhash_init(sw_refhash *h);
void sw_refhash_bytes(sw_refhash *h, const void *data, size_t len);
void sw_refhash_u64(sw_refhash *h, uint64_t v);
/* Hashes the bits of v, with -0 taken as 0 so equal values hash equally. */
void sw_refhash_double(sw_refhash *h, double v);
void sw_refhash_final(const sw_refhash *h, sw_refkey *key);

/* The scene part of a key: the version, the volume, the transfer function,
 * shading, and the reference options that change the image (step and stop
 * opacity; not the thread count, which does not). */
void sw_refkey_scene(sw_refhash *h, const sw_volume *vol, const sw_tf *tf,
                     const sw_raycast_opts *ropts);
/* The key of one view of a scene hashed by sw_refkey_scene. */
void sw_refkey_view(sw_refkey *key, const sw_refhash *scene, const sw_view *view);
/* 32 lowercase hex digits and a NUL. */
void sw_refkey_hex(const sw_refkey *key, char hex[33]);

/* The default cache folder: $SHEARWARP_CACHE, else $XDG_CACHE_HOME/shearwarp,
 * else $HOME/.cache/shearwarp, else build/refcache. */
void sw_refcache_default_dir(char *buf, size_t len);

/* What was recorded about an entry when it was computed. */
typedef struct sw_refcache_meta {
  double ms;     /* the reference's render time */
  int threads;   /* with how many threads (0: unknown) */
} sw_refcache_meta;

/* Reads the entry for key: 0 and a new image in *out on a hit; SW_ENOTFOUND
 * when there is none; another error, explained in diag, when an entry
 * exists but is unreadable, of another size or fails its checksum. */
int sw_refcache_load(const char *dir, const sw_refkey *key, int width, int height,
                     int channels, sw_image **out, sw_refcache_meta *meta,
                     sw_diag *diag);
/* Writes the entry for key (creating dir and its parents), atomically. */
int sw_refcache_store(const char *dir, const sw_refkey *key, const sw_image *img,
                      const sw_refcache_meta *meta, sw_diag *diag);
/* Path of an entry's image, for messages and tests. */
void sw_refcache_path(char *buf, size_t len, const char *dir, const sw_refkey *key);

/* A cache in use by one run, with its counters. */
typedef struct sw_refcache {
  const char *dir;
  int cached, computed;   /* references found and computed */
  double compute_ms;      /* wall time spent computing */
  int store_failed;       /* a store failed once (warned, not fatal) */
} sw_refcache;

/* The reference image of view: from the cache when it holds a valid entry,
 * else computed with sw_raycast_render and stored.  *was_cached says which;
 * *meta gets the entry's recorded time.  A corrupt entry or a cache folder
 * that cannot be written is reported on stderr and otherwise ignored; only
 * the ray caster's own failure is an error. */
int sw_refcache_get(sw_refcache *c, const sw_refhash *scene, const sw_volume *vol,
                    const sw_tf *tf, const sw_view *view, const sw_raycast_opts *ropts,
                    sw_image **out, int *was_cached, sw_refcache_meta *meta,
                    sw_diag *diag);

#endif
