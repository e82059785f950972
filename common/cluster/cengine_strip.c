/* cengine_strip.c: a STRIP that came back (sw_cengine_strip): which strip
 * of the frame it answers, its scanlines merged (first copy wins), its
 * timing, and the final pixels warped as their rows come in. */
#include "cengine_int.h"

#include <limits.h>
#include <string.h>

#include "sw_now.h"

/* Warping as the scanlines come (sw_cengine_opts.warp_late off): a final
 * pixel whose footprint starts on intermediate row r reads rows r and r + 1
 * (those inside the image), so it can be warped once both are merged.
 * Each pixel is warped exactly once: when the frame's first strip is
 * merged (or at its end) when it reads no row at all, else when the last
 * of its rows comes. */
void
sw__cengine_warp_outside(sw_cengine *ce)
{
  sw__cframe *F = ce->fr;
  if (F->outside_done)
    return;
  F->outside_done = 1;
  int ch = sw_renderer_classifier(ce->r)->channels;
  double t0 = sw_now_ms();
  sw_warp_rows_reading(&F->f, F->inter, ch, F->img, 0, F->img->height, LONG_MIN, -2);
  sw_warp_rows_reading(&F->f, F->inter, ch, F->img, 0, F->img->height, F->f.height, LONG_MAX);
  F->warp_ms += sw_now_ms() - t0;
  ce->warp_total_ms += sw_now_ms() - t0;
}

/* Scanlines [s0, s1) were just merged (and marked covered). */
static void
sw__warp_run(sw_cengine *ce, int s0, int s1)
{
  sw__cframe *F = ce->fr;
  const int H = F->f.height;
  int a = s0, b = s1;   /* the run of merged scanlines they are now part of */
  while (a > 0 && F->covered[a - 1])
    a--;
  while (b < H && F->covered[b])
    b++;
  /* Pixels starting on row r read r and r + 1: those reading one of
   * [s0, s1) whose other row is in [a, b) or outside the image. */
  long lo = (s0 > a || s0 == 0) ? s0 - 1 : s0;
  long hi = (s1 < b || s1 == H) ? s1 - 1 : s1 - 2;
  int ch = sw_renderer_classifier(ce->r)->channels;
  double t0 = sw_now_ms();
  sw_warp_rows_reading(&F->f, F->inter, ch, F->img, 0, F->img->height, lo, hi);
  F->warp_ms += sw_now_ms() - t0;
  ce->warp_total_ms += sw_now_ms() - t0;
}

/* The strip of the selected frame worker id's answer m is for: 0 with *hit
 * (not done, the earliest sent), 1 when it is a copy of a strip whose
 * scanlines came first from others (its timing is measured: nothing to
 * merge), or an error. */
int
sw__cengine_match(sw_cengine *ce, int id, const sw_msg_strip *m, sw__strip **out,
                  sw_diag *diag)
{
  /* The strip must match one assigned to this worker; a copy of a strip
   * that another worker already delivered is ignored (first answer wins).
   * Partials with the same range (m1's, all [0, height)) come back in the
   * order their FRAMEs were sent, which is not the order of the list when a
   * lost worker's partial was handed to this one: take the earliest sent. */
  sw__strip *hit = NULL, *dup = NULL;
  for (int i = 0; i < ce->fr->nstrips; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->v0 == (int)m->v0 && s->v1 == (int)m->v1 && s->owner == id) {
      if (!s->done && s->sent) {
        if (hit == NULL || s->seq < hit->seq)
          hit = s;
        continue;
      }
      dup = s;
    }
  }
  *out = hit;
  if (hit == NULL && dup != NULL) {
    /* Its scanlines came first from others (a re-issue): nothing to merge,
     * but its timing is a measurement of this worker's speed. */
    if (dup->sent && !dup->arrived && dup->mode == SW_FRAME_SHEARED) {
      dup->arrived = 1;
      dup->ms = m->render_ms;
      dup->samples = m->samples;
      double samples = sw_planes_cost(&ce->fr->pf, dup->v0, dup->v1);
      sw__cengine_measure(ce, id, samples, m->render_ms, m->cpu_ms, m->cpu_share);
    }
    return 1;
  }
  if (hit == NULL)
    return sw_diag_set(diag, SW_EPROTO, "cluster: strip [%u, %u) was not given to worker %d",
                       m->v0, m->v1, id);
  return 0;
}

/* Strip hit came back from worker id (merged): its timing. */
void
sw__cengine_arrived(sw_cengine *ce, int id, sw__strip *hit, const sw_msg_strip *m)
{
  hit->arrived = 1;
  hit->ms = m->render_ms;
  hit->samples = m->samples;
  /* Its speed sample is the work the partition gave it, in the units the
   * partition divides: what it reports compositing (m1: early termination
   * leaves 20-45%) or the scanlines an m2 block covers (up to 2.4x its
   * rows) would make equal workers look different and move the partition
   * (issue 16). */
  double cost = sw_cengine_strip_cost(ce, (int)(hit - ce->fr->strips));
  if (hit->mode == SW_FRAME_SHEARED)
    cost = sw__cengine_tau_cost(ce, hit->v0, hit->v1, cost, m->samples);
  sw__cengine_measure(ce, id, cost, m->render_ms, m->cpu_ms, m->cpu_share);
}

int
sw_cengine_strip(sw_cengine *ce, int id, uint32_t frame_id, const sw_msg_strip *m,
                 sw_diag *diag)
{
  sw__cframe *F = sw__cengine_find(ce, frame_id);
  if (F == NULL)
    return sw_diag_set(diag, SW_EPROTO, "cluster: strip for frame %u, which is not in flight",
                       frame_id);
  ce->fr = F;
  if (F->bands)
    return sw_diag_set(diag, SW_EPROTO, "cluster: a STRIP for frame %u, which asked for bands",
                       frame_id);
  int ch = sw_renderer_classifier(ce->r)->channels;
  int want = sw__cengine_partial(ce) ? ch + 1 : ch;
  if ((int)m->width != ce->fr->f.width || m->channels != want)
    return sw_diag_set(diag, SW_EPROTO, "cluster: strip %ux%d channels, the frame is %dx%d",
                       m->width, m->channels, ce->fr->f.width, want);
  sw__strip *hit;
  int r = sw__cengine_match(ce, id, m, &hit, diag);
  if (r != 0)
    return r < 0 ? r : ce->fr->remaining == 0;
  if (hit->mode == SW_FRAME_SWAP) {
    ce->swap_fails = 0;   /* a swap went through */
    /* A region composited over every rank: its colour is the image's. */
    size_t npix = (size_t)(hit->v1 - hit->v0) * (size_t)ce->fr->f.width;
    float *dst = ce->fr->inter + (size_t)hit->v0 * (size_t)ce->fr->f.width * (size_t)ch;
    for (size_t i = 0; i < npix; i++)
      for (int c = 0; c < ch; c++)
        dst[i * (size_t)ch + (size_t)c] = m->data[i * (size_t)want + (size_t)c];
    hit->merged = hit->v1 - hit->v0;
    hit->done = 1;
    ce->fr->remaining--;
  } else if (hit->mode != SW_FRAME_SHEARED) {
    size_t n = (size_t)(hit->v1 - hit->v0) * (size_t)ce->fr->f.width * (size_t)want;
    if (sw_grow((void **)&hit->part, &hit->part_cap, n, sizeof *hit->part))
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory for a partial image");
    memcpy(hit->part, m->data, n * sizeof *hit->part);
    hit->merged = hit->v1 - hit->v0;
    hit->done = 1;
    ce->fr->remaining--;
  } else {
    /* Only the scanlines no other copy delivered first. */
    const size_t row = (size_t)ce->fr->f.width * (size_t)ch;
    for (int v = hit->v0; v < hit->v1;) {
      if (ce->fr->covered[v]) {
        v++;
        continue;
      }
      int e = v;
      while (e < hit->v1 && !ce->fr->covered[e])
        ce->fr->covered[e++] = 1;
      /* Copied, then warped from the copy: warping straight from the
       * ring (rows apart, or the strip's rows where they lie and the seams
       * from the copy) cost the warp more than this copy (README, issue 12
       * loopback). */
      sw_partition_merge_strip(ce->fr->inter, ce->fr->f.width, ch, v, e,
                               m->data + (size_t)(v - hit->v0) * row);
      if (ce->fr->warp_ready) {
        sw__cengine_warp_outside(ce);
        sw__warp_run(ce, v, e);
      }
      hit->merged += e - v;
      v = e;
    }
    sw__cengine_mark_covered(ce);   /* hit, and every other copy now covered */
  }
  sw__cengine_arrived(ce, id, hit, m);
  return ce->fr->remaining == 0;
}

