/* wengine.c: the worker side of a cluster frame (see sw_wengine.h). */
#include "sw_wengine.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sw_band.h"
#include "sw_bswap.h"
#include "sw_cpus.h"
#include "sw_composite.h"
#include "sw_frame.h"
#include "sw_image.h"
#include "sw_mip.h"
#include "sw_partition.h"
#include "sw_pool.h"
#include "sw_renderer.h"
#include "sw_rowext.h"
#include "sw_rowstore.h"
#include "sw_shmring.h"
#include "sw_now.h"

/* m1's binary swap (sw_partition.h, sw_bswap_step_at): the frame's partial
 * image stays here (w->fr.inter, w->alpha) while the rounds go on.  Round r
 * sends the half this worker does not keep to its partner and composites
 * the partner's copy of the half it keeps; a half may arrive before its
 * round (a partner further on), or before its FRAME (a partner that got
 * its FRAME first), so they wait in `held`. */
#define SW__SWAP_HELD 32
#define SW__PEER_QUEUE 16
/* How often a worker looks for its CPU quota's files again (ms), in case
 * it was moved to another cgroup; between, each FRAME rereads the files it
 * has open. */
#define SW__QUOTA_REOPEN_MS 1000.0

typedef struct {
  uint32_t frame, from;
  sw_msg_strip strip;   /* owned */
} sw__half;

typedef struct {
  int active;
  uint32_t frame;
  int p, rank, rounds, round;
  int sent;             /* rounds whose half has been queued */
  int width, height;
  uint32_t ranks[SW_PROTO_MAX_PEERS];
  double render_ms, cpu_ms, cpu_share;
  uint64_t samples;
  int level;            /* zlib level of its messages (by its FRAME) */
} sw__swap;

typedef struct {
  uint32_t dest;
  sw_msgbuf buf;
} sw__peer_msg;

struct sw_wengine {
  int threads;
  double slow;
  int strip_level;      /* zlib level of the STRIPs it answers */
  int strip_auto;       /* the coordinator may ask for them raw or stored (SW_FRAME_RAW, _STORED) */
  /* Encoding (deflating) its last STRIP: wall and CPU ms, which the next
   * STRIP reports with its render (issue 11: at level 1 a cthead strip's
   * deflate costs about what its render does, out of the same quota). */
  double enc_ms, enc_cpu_ms;
  sw_pool *pool;
  int have_scene;
  sw_msg_scene scene;    /* owned copy */
  sw_classifier cls;
  sw_frame_scene fscene; /* what of the scene shapes its frames */
  sw_rowstore ax[3];     /* the rows it was sent, per axis */
  /* Where each axis's rows hold anything (sw_rowext.h), as the serial
   * renderer gives its walk: without it a worker composited the same
   * scanlines 10-25% slower (README, issue 12's CPU budget).  Built again
   * at a FRAME after that axis's rows changed. */
  sw_rowext *ext[3];
  int ext_stale[3];
  sw_frame fr;           /* factorization, tables, intermediate image, job */
  float *alpha, *pack;   /* partial images' opacity; STRIP payloads, BAND border rows */
  size_t alpha_cap, pack_cap;
  sw_shmring *ring;      /* the coordinator's ring for answer bodies (borrowed), or NULL */
  uint64_t shm_sent;     /* answers whose body went through it */
  /* Its CPU quota's files, kept open (sw_cpus_quota_files: a FRAME's read
   * is a pread of each, where opening them every FRAME cost about 2% of a
   * small frame), and when they were found (ms). */
  sw_cpus_quota_files quota;
  double quota_at;
  sw_image *band;        /* BAND answers: the final image its bands are warped into */
  sw_band_run *runs;     /* and each final row's run of pixels */
  size_t runs_cap;
  /* Binary swap. */
  int have_self;
  uint32_t self;
  int frames_seen;
  uint32_t last_frame;  /* the id of the last FRAME */
  sw__swap swap;
  sw__half held[SW__SWAP_HELD];
  int nheld;
  float *half_c, *half_a;
  size_t half_cap, half_acap;
  sw__peer_msg queue[SW__PEER_QUEUE];
  int qhead, qn;
};

int
sw_wengine_create(sw_wengine **out, int threads, double slow, sw_diag *diag)
{
  *out = NULL;
  if (!(slow >= 1.0 && slow <= 1000.0))
    return sw_diag_set(diag, SW_ERANGE, "worker: slow factor %g is outside [1, 1000]", slow);
  sw_wengine *w = calloc(1, sizeof *w);
  if (w == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory");
  int err = sw_pool_create(&w->pool, threads, diag);
  if (err) {
    free(w);
    return err;
  }
  w->threads = sw_pool_threads(w->pool);
  w->slow = slow;
  w->strip_level = 1;
  sw_frame_init(&w->fr);
  *out = w;
  return 0;
}

static void
sw__scene_reset(sw_wengine *w)
{
  for (int a = 0; a < 3; a++) {
    sw_rowstore_clear(&w->ax[a]);
    sw_rowext_free(w->ext[a]);
    w->ext[a] = NULL;
  }
  if (w->have_scene) {
    sw_classifier_destroy(&w->cls);
    free(w->scene.alpha);
    free(w->scene.color);
  }
  memset(&w->scene, 0, sizeof w->scene);
  sw_frame_new_scene(&w->fr);
  w->have_scene = 0;
}

void
sw_wengine_free(sw_wengine *w)
{
  if (w == NULL)
    return;
  sw__scene_reset(w);
  sw_pool_free(w->pool);
  sw_frame_destroy(&w->fr);
  free(w->alpha);
  free(w->pack);
  sw_image_free(w->band);
  free(w->runs);
  sw_cpus_quota_close(&w->quota);
  for (int i = 0; i < w->nheld; i++)
    sw_proto_strip_free(&w->held[i].strip);
  for (int i = 0; i < SW__PEER_QUEUE; i++)
    sw_msgbuf_free(&w->queue[i].buf);
  free(w->half_c);
  free(w->half_a);
  free(w);
}

void
sw_wengine_set_strip_level(sw_wengine *w, int level)
{
  if ((level >= 0 && level <= 9) || level == SW_PROTO_LEVEL_RAW || level == SW_PROTO_LEVEL_RUNS)
    w->strip_level = level;
}

void
sw_wengine_set_ring(sw_wengine *w, sw_shmring *ring)
{
  w->ring = ring;
}

uint64_t
sw_wengine_shm_sent(const sw_wengine *w)
{
  return w->shm_sent;
}

void
sw_wengine_set_strip_auto(sw_wengine *w, int on)
{
  w->strip_auto = on != 0;
}

size_t
sw_wengine_bytes_held(const sw_wengine *w)
{
  return w->ax[0].bytes + w->ax[1].bytes + w->ax[2].bytes;
}

static int
sw__on_scene(sw_wengine *w, sw_msg_scene *m, sw_diag *diag)
{
  sw__scene_reset(w);
  int err = sw_proto_scene_classifier(&w->cls, m, diag);
  if (err)
    return err;
  /* Keep the scene; its arrays are taken over. */
  w->scene = *m;
  m->alpha = NULL;
  m->color = NULL;
  const sw_msg_scene *sc = &w->scene;
  w->fscene = (sw_frame_scene){
    .dims = { sc->dims[0], sc->dims[1], sc->dims[2] },
    .spacing = { sc->spacing[0], sc->spacing[1], sc->spacing[2] },
    .cls = &w->cls, .depth = sc->depth, .substeps = sc->substeps, .shade = sc->shade,
    .supersample = sc->supersample, .stop_alpha = sc->stop_alpha,
    .rotated = sc->rotated, .cropped = sc->cropped, .crop_diag = sc->crop_diag,
    .mode = sc->mode,
  };
  memcpy(w->fscene.crop_centre, sc->crop_centre, sizeof w->fscene.crop_centre);
  w->fscene.nclip = sc->nclip;                            /* clinical: clip planes */
  memcpy(w->fscene.clip, sc->clip, sizeof w->fscene.clip);
  memcpy(w->fscene.rot, sc->rot, sizeof w->fscene.rot);   /* clinical: patient frame */
  w->have_scene = 1;
  return 0;
}

/* The partial encoding of an axis, created empty on first use. */
static int
sw__axis_init(sw_wengine *w, int axis, sw_diag *diag)
{
  if (w->ax[axis].enc.rows != NULL)
    return 0;
  return sw_rowstore_init(&w->ax[axis], w->fscene.dims, axis, w->scene.depth, diag);
}

static int
sw__on_rows(sw_wengine *w, sw_msg_rows *m, sw_diag *diag)
{
  if (!w->have_scene)
    return sw_diag_set(diag, SW_EPROTO, "worker: ROWS before SCENE");
  int err = sw_proto_rows_check(m, &w->scene, diag);
  if (err)
    return err;
  if ((err = sw__axis_init(w, m->axis, diag)) != 0)
    return err;
  sw_rowstore *a = &w->ax[m->axis];
  for (int d = 0; d < 3; d++)
    if (m->n[d] != a->enc.n[d])
      return sw_diag_set(diag, SW_EPROTO, "worker: ROWS for a %ux%ux%u grid, the scene has %zux%zux%zu",
                         m->n[0], m->n[1], m->n[2], a->enc.n[0], a->enc.n[1], a->enc.n[2]);
  w->ext_stale[m->axis] = 1;
  return sw_rowstore_add(a, m, diag);
}

/* The --slow stretch.  A sleep overshoots by some 50-100 us, which on a
 * sub-millisecond strip would make a 2x worker look 3x slow: sleep to just
 * before the end, then wait out the rest. */
static void
sw__sleep_ms(double ms)
{
  if (!(ms > 0))
    return;
  const double end = sw_now_ms() + ms, nap = ms - 0.2;
  if (nap > 0) {
    struct timespec ts = { (time_t)(nap / 1000.0), (long)(fmod(nap, 1000.0) * 1e6) };
    while (nanosleep(&ts, &ts) != 0)
      ;
  }
  while (sw_now_ms() < end)
    ;
}

/* Colour then opacity per pixel, rows [v0, v1) of the partial image, into
 * w->pack (the layout of a partial STRIP). */
static int
sw__pack_partial(sw_wengine *w, int width, int v0, int v1, sw_diag *diag)
{
  const int ch = w->cls.channels;
  size_t npix = (size_t)width * (size_t)(v1 - v0);
  if (sw_grow((void **)&w->pack, &w->pack_cap, npix * (size_t)(ch + 1), sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory");
  const float *c = w->fr.inter + (size_t)v0 * (size_t)width * (size_t)ch;
  const float *a = w->alpha + (size_t)v0 * (size_t)width;
  for (size_t i = 0; i < npix; i++) {
    for (int k = 0; k < ch; k++)
      w->pack[i * (size_t)(ch + 1) + (size_t)k] = c[i * (size_t)ch + (size_t)k];
    w->pack[i * (size_t)(ch + 1) + (size_t)ch] = a[i];
  }
  return 0;
}

static void
sw__held_remove(sw_wengine *w, int i)
{
  sw_proto_strip_free(&w->held[i].strip);
  w->held[i] = w->held[--w->nheld];
}

/* Round r's half from the partner, if it came. */
static int
sw__held_find(const sw_wengine *w, uint32_t frame, uint32_t from, const sw_strip *keep)
{
  for (int i = 0; i < w->nheld; i++) {
    const sw__half *h = &w->held[i];
    if (h->frame == frame && h->from == from && (int)h->strip.v0 == keep->v0 &&
        (int)h->strip.v1 == keep->v1)
      return i;
  }
  return -1;
}

/* Runs the binary swap as far as the halves that are in allow: sends this
 * round's half (once), composites the partner's, and after the last round
 * answers the coordinator with the region this worker owns. */
static int
sw__swap_advance(sw_wengine *w, sw_msgbuf *out, sw_diag *diag)
{
  sw__swap *sw = &w->swap;
  const int ch = w->cls.channels;
  while (sw->active) {
    if (sw->round == sw->rounds) {
      sw_strip reg;
      sw_bswap_region(&reg, sw->p, sw->height, sw->rank, sw->rounds);
      sw->active = 0;
      if (reg.v1 <= reg.v0)
        return 0;   /* owns nothing (an image lower than p scanlines) */
      int err = sw__pack_partial(w, sw->width, reg.v0, reg.v1, diag);
      if (err)
        return err;
      sw_msg_strip sm = { .v0 = (uint32_t)reg.v0, .v1 = (uint32_t)reg.v1,
                          .width = (uint32_t)sw->width, .channels = ch + 1,
                          .render_ms = sw->render_ms, .samples = sw->samples,
                          .cpu_ms = sw->cpu_ms, .cpu_share = sw->cpu_share, .data = w->pack };
      return sw_proto_encode_strip(out, sw->frame, &sm, sw->level, diag);
    }
    sw_bswap_step st;
    sw_bswap_step_at(&st, sw->p, sw->height, sw->rank, sw->round);
    const uint32_t partner = sw->ranks[st.partner];
    if (sw->sent <= sw->round) {
      sw->sent = sw->round + 1;
      if (st.send.v1 > st.send.v0) {
        if (w->qn == SW__PEER_QUEUE)
          return sw_diag_set(diag, SW_EINVAL, "worker: peer messages not taken");
        sw__peer_msg *q = &w->queue[(w->qhead + w->qn) % SW__PEER_QUEUE];
        int err = sw__pack_partial(w, sw->width, st.send.v0, st.send.v1, diag);
        if (err)
          return err;
        sw_msg_strip sm = { .v0 = (uint32_t)st.send.v0, .v1 = (uint32_t)st.send.v1,
                            .width = (uint32_t)sw->width, .channels = ch + 1,
                            .data = w->pack };
        sw_msgbuf_clear(&q->buf);
        if ((err = sw_proto_encode_strip(&q->buf, sw->frame, &sm, sw->level, diag)) != 0)
          return err;
        q->dest = partner;
        w->qn++;
      }
    }
    if (st.keep.v1 > st.keep.v0) {
      int i = sw__held_find(w, sw->frame, partner, &st.keep);
      if (i < 0)
        return 0;   /* wait for the partner */
      const sw_msg_strip *h = &w->held[i].strip;
      if ((int)h->width != sw->width || h->channels != ch + 1) {
        sw__held_remove(w, i);
        return sw_diag_set(diag, SW_EPROTO, "worker: a peer's half of frame %u is %ux%d, not %dx%d",
                           (unsigned)sw->frame, (unsigned)h->width, h->channels, sw->width, ch + 1);
      }
      size_t npix = (size_t)sw->width * (size_t)(st.keep.v1 - st.keep.v0);
      if (sw_grow((void **)&w->half_c, &w->half_cap, npix * (size_t)ch, sizeof(float)) ||
          sw_grow((void **)&w->half_a, &w->half_acap, npix, sizeof(float)))
        return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory");
      for (size_t x = 0; x < npix; x++) {
        for (int k = 0; k < ch; k++)
          w->half_c[x * (size_t)ch + (size_t)k] = h->data[x * (size_t)(ch + 1) + (size_t)k];
        w->half_a[x] = h->data[x * (size_t)(ch + 1) + (size_t)ch];
      }
      const size_t pix = (size_t)st.keep.v0 * (size_t)sw->width;
      float *mc = w->fr.inter + pix * (size_t)ch, *ma = w->alpha + pix;
      if (w->scene.mode != SW_MODE_COMPOSITE)   /* max (min) is exact in any order */
        sw_mip_select(w->scene.mode, mc, ma, mc, ma, w->half_c, w->half_a, npix, ch);
      else if (st.front)
        sw_partition_over(mc, ma, mc, ma, w->half_c, w->half_a, npix, ch);
      else
        sw_partition_over(mc, ma, w->half_c, w->half_a, mc, ma, npix, ch);
      sw__held_remove(w, i);
    }
    sw->round++;
  }
  return 0;
}

int
sw_wengine_handle_peer(sw_wengine *w, uint32_t from, sw_msg *m, sw_msgbuf *out, sw_diag *diag)
{
  if (m->h.type != SW_MSG_STRIP)
    return 0;
  sw_msg_strip *s = &m->u.strip;
  if (s->body == SW_STRIP_BODY_SHM)
    return sw_diag_set(diag, SW_EPROTO, "worker: a peer's half with its body in shared memory");
  const uint32_t frame = m->h.id;
  if (w->frames_seen && frame < w->last_frame)
    return 0;   /* a frame given up: nothing to do with it */
  sw__swap *sw = &w->swap;
  if (frame == w->last_frame && w->frames_seen) {
    /* Its own frame: once the swap is over (or given up for a FRAME that
     * replaced it) a half is of no use; before, it must be the half of a
     * round to come, from that round's partner. */
    if (!sw->active || sw->frame != frame)
      return 0;
    int ok = 0;
    if (sw->active && sw->frame == frame && (int)s->width == sw->width &&
        s->channels == w->cls.channels + 1) {
      for (int r = sw->round; r < sw->rounds && !ok; r++) {
        sw_bswap_step st;
        sw_bswap_step_at(&st, sw->p, sw->height, sw->rank, r);
        ok = sw->ranks[st.partner] == from && st.keep.v0 == (int)s->v0 &&
             st.keep.v1 == (int)s->v1;
      }
    }
    if (!ok)
      return sw_diag_set(diag, SW_EPROTO,
                         "worker: peer %u sent rows [%u, %u) of frame %u, which are not its to send",
                         (unsigned)from, (unsigned)s->v0, (unsigned)s->v1, (unsigned)frame);
    if (sw__held_find(w, frame, from, &(sw_strip){ (int)s->v0, (int)s->v1 }) >= 0)
      return sw_diag_set(diag, SW_EPROTO, "worker: peer %u sent rows [%u, %u) of frame %u twice",
                         (unsigned)from, (unsigned)s->v0, (unsigned)s->v1, (unsigned)frame);
  }
  /* A later frame's half waits for its FRAME; the oldest goes when full. */
  if (w->nheld == SW__SWAP_HELD) {
    int old = 0;
    for (int i = 1; i < w->nheld; i++)
      if (w->held[i].frame < w->held[old].frame)
        old = i;
    sw__held_remove(w, old);
  }
  w->held[w->nheld++] = (sw__half){ frame, from, *s };
  s->data = NULL;   /* taken over */
  return sw->active && sw->frame == frame ? sw__swap_advance(w, out, diag) : 0;
}

int
sw_wengine_peer_take(sw_wengine *w, uint32_t *dest, sw_msgbuf *out)
{
  if (w->qn == 0)
    return 0;
  sw__peer_msg *q = &w->queue[w->qhead];
  sw_msgbuf t = *out;
  *out = q->buf;
  q->buf = t;
  sw_msgbuf_clear(&q->buf);
  *dest = q->dest;
  w->qhead = (w->qhead + 1) % SW__PEER_QUEUE;
  w->qn--;
  return 1;
}

/* Pixel px of a row of ch channels is +0 in every channel (what the
 * coordinator writes for the pixels a BAND's runs leave out). */
static int
sw__zero_px(const float *row, int px, int ch)
{
  /* Bits, not a memcmp call a pixel (2% of a cthead worker's frame): -0
   * is not +0 either way. */
  return sw_pixel_zero(row + (size_t)px * (size_t)ch, ch);
}

/* A sheared strip's answer as a BAND (sw_proto_frame.h): its band of the
 * final image warped here with the serial warp's code (sw_band.h), each
 * row's run trimmed of the zero pixels at its ends, and its border rows
 * for the seams the coordinator warps. */
static int
sw__answer_band(sw_wengine *w, uint32_t id, const sw_view *view, const sw_msg_strip *sm,
                int level, sw_msgbuf *out, sw_diag *diag)
{
  const double t0 = sw_now_ms();
  const sw_factor *f = &w->fr.f;
  const int ch = w->cls.channels, v0 = (int)sm->v0, v1 = (int)sm->v1;
  sw_image *img = w->band;
  if (img != NULL &&
      (img->width != view->width || img->height != view->height || img->channels != ch)) {
    sw_image_free(img);
    w->band = NULL;
  }
  int err;
  if (w->band == NULL && (err = sw_image_create(&w->band, view->width, view->height, ch, diag)))
    return err;
  img = w->band;
  const size_t row = (size_t)f->width * (size_t)ch;
  if (sw_grow((void **)&w->runs, &w->runs_cap, (size_t)img->height, sizeof *w->runs) ||
      sw_grow((void **)&w->pack, &w->pack_cap, 2 * row, sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory for a band");
  memcpy(w->pack, w->fr.inter + (size_t)v0 * row, row * sizeof(float));
  if (v1 - v0 > 1)
    memcpy(w->pack + row, w->fr.inter + (size_t)(v1 - 1) * row, row * sizeof(float));
  long lo, hi;
  sw_band_rows(v0, v1, f->height, &lo, &hi);
  int y0 = -1, y1 = 0;
  for (int py = 0; py < img->height; py++) {
    int a, b;
    sw_band_span(f, img->width, py, lo, hi, &a, &b);
    const float *p = img->px + (size_t)py * (size_t)img->width * (size_t)ch;
    if (b > a)
      sw_warp_rows_reading(f, w->fr.inter, ch, img, py, py + 1, lo, hi);
    while (a < b && sw__zero_px(p, a, ch))
      a++;
    while (b > a && sw__zero_px(p, b - 1, ch))
      b--;
    w->runs[py] = (sw_band_run){ (uint32_t)a, (uint32_t)b };
    if (b > a) {
      y0 = y0 < 0 ? py : y0;
      y1 = py + 1;
    }
  }
  if (y0 < 0)
    y0 = y1 = 0;
  sw_msg_band bm = { .strip = *sm, .warp_ms = sw_now_ms() - t0,
                     .image_width = (uint32_t)img->width, .image_height = (uint32_t)img->height,
                     .y0 = (uint32_t)y0, .y1 = (uint32_t)y1, .runs = w->runs + y0,
                     .border = w->pack, .image = img->px };
  bm.strip.data = NULL;
  if (w->ring != NULL) {
    /* On the coordinator's host: the body into the shared ring, when it
     * has room (else over TCP, below). */
    size_t nb = sw_proto_band_bytes(&bm, diag);
    uint64_t pos;
    void *p;
    if (nb == 0)
      return SW_ERANGE;
    if (sw_shmring_reserve(w->ring, nb, &pos, &p) == 0) {
      sw_proto_band_body(&bm, p);
      sw_shmring_commit(w->ring, pos + nb);
      w->shm_sent++;
      return sw_proto_encode_band_shm(out, id, &bm, pos, diag);
    }
  }
  return sw_proto_encode_band(out, id, &bm, level, diag);
}

/* A STRIP answer: its body into the shared ring when there is one with
 * room, else a zlib stream over TCP. */
static int
sw__answer_strip(sw_wengine *w, uint32_t id, const sw_msg_strip *sm, int level,
                 sw_msgbuf *out, sw_diag *diag)
{
  if (w->ring != NULL) {
    size_t nb = sw_proto_strip_bytes(sm, diag);
    uint64_t pos;
    void *p;
    if (nb == 0)
      return SW_ERANGE;
    if (sw_shmring_reserve(w->ring, nb, &pos, &p) == 0) {
      memcpy(p, sm->data, nb);
      sw_shmring_commit(w->ring, pos + nb);
      w->shm_sent++;
      return sw_proto_encode_strip_shm(out, id, sm, pos, diag);
    }
  }
  return sw_proto_encode_strip(out, id, sm, level, diag);
}

/* The axis's row index for the frame's walk (composite mode only, as the
 * serial renderer's), built again when its rows changed. */
static int
sw__axis_ext(sw_wengine *w, int axis, sw_diag *diag)
{
  w->fr.job.ext = NULL;
  if (w->scene.mode != SW_MODE_COMPOSITE)
    return 0;
  if (w->ext[axis] == NULL || w->ext_stale[axis]) {
    sw_rowext_free(w->ext[axis]);
    w->ext[axis] = NULL;
    int err = sw_rowext_build(&w->ext[axis], &w->ax[axis].enc, diag);
    if (err)
      return err;
    w->ext_stale[axis] = 0;
  }
  w->fr.job.ext = w->ext[axis];
  return 0;
}

static int
sw__on_frame(sw_wengine *w, uint32_t id, const sw_msg_frame *m, sw_msgbuf *out,
             sw_diag *diag)
{
  if (!w->have_scene)
    return sw_diag_set(diag, SW_EPROTO, "worker: FRAME before SCENE");
  /* A new frame ends any swap still waiting (the coordinator gave it up),
   * and the halves held for frames before this one. */
  w->swap.active = 0;
  w->last_frame = id;
  w->frames_seen = 1;
  for (int i = w->nheld - 1; i >= 0; i--)
    if (w->held[i].frame < id)
      sw__held_remove(w, i);
  int rank = -1;
  if (m->mode == SW_FRAME_SWAP) {
    if (!w->have_self)
      return sw_diag_set(diag, SW_EPROTO, "worker: binary-swap frame %u before PEERS", id);
    for (uint32_t i = 0; i < m->nranks; i++)
      if (m->ranks[i] == w->self)
        rank = (int)i;
    if (rank < 0)
      return sw_diag_set(diag, SW_EPROTO, "worker: binary-swap frame %u does not list this worker (%u)",
                         id, (unsigned)w->self);
    if (m->nstrips != 1)
      return sw_diag_set(diag, SW_EPROTO, "worker: binary-swap frame %u must list one strip", id);
  }
  sw_frame *fr = &w->fr;
  const sw_factor *f = &fr->f;
  int err = sw_frame_begin(fr, &w->fscene, &m->view, diag);
  if (err)
    return err;
  if (f->axis != m->axis)
    return sw_diag_set(diag, SW_EPROTO, "worker: frame %u factored to axis %d, the coordinator said %d",
                       id, f->axis, m->axis);
  if ((err = sw__axis_init(w, f->axis, diag)) != 0 ||
      (err = sw_frame_prepare(fr, &w->fscene, &w->ax[f->axis].enc, diag)) != 0 ||
      (err = sw__axis_ext(w, f->axis, diag)) != 0)
    return err;
  const int ch = w->cls.channels;
  sw_composite_job *job = &fr->job;
  /* Partial images (m1 layers, m2 rows) also carry their opacity. */
  const int partial = m->mode != SW_FRAME_SHEARED;
  if (m->mode == SW_FRAME_LAYERS || m->mode == SW_FRAME_SWAP) {
    if (m->hi > w->ax[f->axis].enc.layers)
      return sw_diag_set(diag, SW_EPROTO, "worker: layers [%u, %u) beyond the %zu of axis %d",
                         m->lo, m->hi, w->ax[f->axis].enc.layers, f->axis);
    job->layer_lo = m->lo;
    job->layer_hi = m->hi;
  } else if (m->mode == SW_FRAME_ROWS) {
    if (m->hi > f->n[1])
      return sw_diag_set(diag, SW_EPROTO, "worker: rows [%u, %u) beyond the %zu of axis %d",
                         m->lo, m->hi, f->n[1], f->axis);
    job->row_lo = m->lo;
    job->row_hi = m->hi;
  }
  if (partial && sw_grow((void **)&w->alpha, &w->alpha_cap, (size_t)f->width * (size_t)f->height,
                         sizeof(float)))
    return sw_diag_set(diag, SW_ENOMEM, "worker: out of memory for a %dx%d opacity image",
                       f->width, f->height);
  /* The cores a quota lets it use, read with every FRAME so that a quota
   * changed mid-run shows on the next strip (issue 11); its threads at
   * most. */
  const double now = sw_now_ms();
  if (!(now - w->quota_at < SW__QUOTA_REOPEN_MS) || w->quota_at == 0) {
    sw_cpus_quota_close(&w->quota);
    sw_cpus_quota_open(&w->quota, NULL);
    w->quota_at = now;
  }
  double share = sw_cpus_quota_read(&w->quota);
  if (share > w->threads)
    share = w->threads;
  const int level = !w->strip_auto                ? w->strip_level
                    : (m->flags & SW_FRAME_RAW)    ? SW_PROTO_LEVEL_RUNS
                    : (m->flags & SW_FRAME_STORED) ? 0
                                                   : w->strip_level;
  for (uint32_t s = 0; s < m->nstrips; s++) {
    int v0 = (int)m->strips[s].v0, v1 = (int)m->strips[s].v1;
    if (v1 > f->height)
      return sw_diag_set(diag, SW_EPROTO, "worker: strip [%d, %d) beyond the %d scanlines of frame %u",
                         v0, v1, f->height, id);
    double s0 = sw_now_ms();
    sw_composite_stats st;
    if ((err = sw_pool_composite(w->pool, job, v0, v1, fr->inter, partial ? w->alpha : NULL,
                                 &st, diag)) != 0)
      return err;
    double ms = sw_now_ms() - s0;
    sw__sleep_ms((w->slow - 1.0) * ms);
    ms = sw_now_ms() - s0;
    /* The render's own CPU time (its pool threads', not the I/O thread's
     * inflating rows meanwhile). */
    double cpu_max, cpu = 0;
    sw_pool_cpu(w->pool, 0, &cpu_max, &cpu);
    if (!(cpu >= 0) || !isfinite(cpu))
      cpu = 0;
    if (m->mode == SW_FRAME_SWAP) {
      if (v0 != 0 || v1 != f->height)
        return sw_diag_set(diag, SW_EPROTO, "worker: binary-swap frame %u covers [%d, %d), not [0, %d)",
                           id, v0, v1, f->height);
      sw__swap *sw = &w->swap;
      *sw = (sw__swap){ .active = 1, .frame = id, .p = (int)m->nranks, .rank = rank,
                        .rounds = sw_bswap_rounds((int)m->nranks), .width = f->width,
                        .height = f->height, .render_ms = ms, .samples = st.samples,
                        .cpu_ms = cpu, .cpu_share = share, .level = level };
      memcpy(sw->ranks, m->ranks, m->nranks * sizeof *m->ranks);
      if (sw->rounds < 0)
        return sw_diag_set(diag, SW_EPROTO, "worker: %u ranks is not a power of two",
                           (unsigned)m->nranks);
      return sw__swap_advance(w, out, diag);
    }
    const float *data = fr->inter + (size_t)v0 * (size_t)f->width * (size_t)ch;
    if (partial) {
      if ((err = sw__pack_partial(w, f->width, v0, v1, diag)) != 0)
        return err;
      data = w->pack;
    }
    sw_msg_strip sm = {
      .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)f->width,
      .channels = partial ? ch + 1 : ch, .render_ms = ms + w->enc_ms, .samples = st.samples,
      .cpu_ms = cpu > 0 ? cpu + w->enc_cpu_ms : 0, .cpu_share = share, .data = (float *)data,
    };
    double e0 = sw_now_ms(), c0 = sw_cpu_ms();
    if (m->flags & SW_FRAME_BANDS)
      err = sw__answer_band(w, id, &m->view, &sm, level, out, diag);
    else
      err = sw__answer_strip(w, id, &sm, level, out, diag);
    if (err)
      return err;
    /* The process's CPU: only this thread runs while it deflates. */
    w->enc_ms = sw_now_ms() - e0;
    w->enc_cpu_ms = sw_cpu_ms() - c0;
    if (!(w->enc_cpu_ms >= 0) || !isfinite(w->enc_cpu_ms))
      w->enc_cpu_ms = 0;
  }
  return 0;
}

static int
sw__on_calibrate(sw_wengine *w, uint32_t id, const sw_msg_calibrate *m, sw_msgbuf *out,
                 sw_diag *diag)
{
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_renderer *r = NULL;
  sw_image *img = NULL;
  static const char ramp[] = "0 0 0\n40 0 0\n255 0.5 1\n";
  int err = sw_volume_phantom(&vol, m->phantom_n, diag);
  if (!err)
    err = sw_tf_parse(&tf, ramp, sizeof ramp - 1, "calibration", diag);
  sw_render_opts o = { .shade = m->shade, .threads = w->threads };
  if (!err)
    err = sw_renderer_create(&r, vol, tf, &o, diag);
  sw_view v = { m->azimuth, m->elevation, (int)m->width, (int)m->height, 1.0 };
  uint64_t samples = 0;
  double ms = 0.0;
  if (!err)
    err = sw_renderer_render(r, &v, &img, diag);   /* builds the encoding, untimed */
  for (uint32_t i = 0; i < m->repeats && !err; i++) {
    double t0 = sw_now_ms();
    err = sw_renderer_render(r, &v, &img, diag);
    double dt = sw_now_ms() - t0;
    sw__sleep_ms((w->slow - 1.0) * dt);
    ms += sw_now_ms() - t0;
    samples += sw_renderer_stats(r)->comp.samples;
  }
  sw_image_free(img);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
  if (err)
    return err;
  sw_msg_calibrate_result res = { ms, samples };
  return sw_proto_encode_calibrate_result(out, id, &res, diag);
}

int
sw_wengine_handle(sw_wengine *w, sw_msg *m, sw_msgbuf *out, sw_diag *diag)
{
  switch (m->h.type) {
  case SW_MSG_SCENE:
    return sw__on_scene(w, &m->u.scene, diag);
  case SW_MSG_ROWS:
    return sw__on_rows(w, &m->u.rows, diag);
  case SW_MSG_DROP_ROWS:
    sw_rowstore_drop(&w->ax[m->u.drop_rows.axis], m->u.drop_rows.index, m->u.drop_rows.count);
    w->ext_stale[m->u.drop_rows.axis] = 1;
    return 0;
  case SW_MSG_FRAME:
    return sw__on_frame(w, m->h.id, &m->u.frame, out, diag);
  case SW_MSG_CALIBRATE:
    return sw__on_calibrate(w, m->h.id, &m->u.calibrate, out, diag);
  case SW_MSG_PEERS:
    w->self = m->u.peers.self;
    w->have_self = 1;
    return 0;
  case SW_MSG_HEARTBEAT: {
    sw_msg_heartbeat hb = { sw_now_ms(), m->u.heartbeat.time_ms };
    return sw_proto_encode_heartbeat(out, m->h.id, &hb, diag);
  }
  default:
    return 0;
  }
}
