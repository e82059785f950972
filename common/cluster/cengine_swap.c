/* cengine_swap.c: the coordinator engine's m1/m2 partial images (see
 * sw_cengine.h, cengine_int.h): planning them, and m1's binary swap among
 * the workers (given up for the coordinator compositing when it fails). */
#include "cengine_int.h"

#include "sw_bswap.h"

#include <stdlib.h>
#include <string.h>

/* A partition is kept while its busiest worker (its units' work over its
 * speed) would take at most this much longer than in the speeds' own
 * partition.  Identical workers' speeds differ by a few percent with the
 * slab or rows they render (a planned sample costs more where fewer rays
 * terminate early), so the speeds' own boundaries wander from frame to
 * frame, and each move past what a worker holds sends it rows again (head
 * big, m1 at p = 3: 60-720 KB in 5 of 8 frames; issue 16).  A worker truly
 * slower or faster (a quota, another job) moves its share by more. */
#define SW__STICK 0.10

/* Whether worker id holds every non-empty row of units [a, b) of e (axis
 * axis): layers (m1: every row of them) or cell rows (m2: over every
 * layer). */
static int
sw__holds(const sw_cengine *ce, int id, int axis, const sw_encoding *e, int layers, int a, int b)
{
  const uint8_t *has = ce->w[id].rows.has[axis];
  const size_t nj = e->n[1], L = e->layers;
  if (b <= a)
    return 1;
  if (has == NULL)
    return 0;
  for (int u = a; u < b; u++) {
    const size_t n = layers ? nj : L;
    for (size_t i = 0; i < n; i++) {
      const size_t row = layers ? (size_t)u * nj + i : i * nj + (size_t)u;
      if (!has[row] && e->rows[row].nruns != 0)
        return 0;
    }
  }
  return 1;
}

/* The time of the busiest worker of parts (unit order; cost per unit c,
 * speed per worker), in cost per speed. */
static double
sw__busiest(const sw_strip *parts, int p, const double *c, const double *speed)
{
  double t = 0.0;
  for (int k = 0; k < p; k++) {
    double w = 0.0;
    for (int u = parts[k].v0; u < parts[k].v1; u++)
      w += c[u];
    t = w / speed[k] > t ? w / speed[k] : t;
  }
  return t;
}

/* parts (units [0, n) of cost c in unit order over ids[0..p), the speeds'
 * own) becomes the last frame's partition of this axis when that is for
 * the same workers, does not balance worse than SW__STICK and the new one
 * would send rows; the one chosen is remembered. */
static void
sw__stick(sw_cengine *ce, const sw_encoding *e, int layers, const int *ids, int p,
          const double *speed, const double *c, int n, sw_strip *parts)
{
  const int axis = ce->fr->f.axis;
  sw__units *last = &ce->units[axis];
  int same = last->n == p && sw_partition_strips_check(last->u, p, n) == 0;
  for (int k = 0; k < p && same; k++)
    same = last->ids[k] == ids[k];
  if (same) {
    int held = 1;
    for (int k = 0; k < p && held; k++)
      held = sw__holds(ce, ids[k], axis, e, layers, parts[k].v0, parts[k].v1);
    if (!held && sw__busiest(last->u, p, c, speed) <=
                     (1.0 + SW__STICK) * sw__busiest(parts, p, c, speed))
      memcpy(parts, last->u, (size_t)p * sizeof *parts);
  }
  last->n = p;
  memcpy(last->ids, ids, (size_t)p * sizeof *ids);
  memcpy(last->u, parts, (size_t)p * sizeof *parts);
}

/* m1 and m2: one partial image per live worker, over a range of layers (m1,
 * slice partition) or of cell rows (m2, volume partition), with the order
 * in which they are composited.  Workers take their ranges in unit order
 * (m1: layer index, whichever way the rays go), so that a worker renders
 * the same layers of an axis from either side. */
int
sw__cengine_plan_partial(sw_cengine *ce, int may_swap, sw_diag *diag)
{
  int ids[SW_CENGINE_MAX_WORKERS], p = 0;
  double speed[SW_CENGINE_MAX_WORKERS];
  for (int i = 0; i < ce->nworkers; i++)
    if (ce->w[i].alive) {
      ids[p] = i;
      speed[p++] = ce->w[i].speed > 0 ? ce->w[i].speed : 1.0;
    }
  if (p == 0)
    return 0;
  const sw_encoding *e = ce->fr->enc;
  const int substeps = sw_renderer_opts(ce->r)->substeps;
  sw_strip parts[SW_CENGINE_MAX_WORKERS];
  if (ce->method == SW_PARTITION_M1) {
    /* Binary swap when every worker can reach the others (and each ends
     * with a region of its own); else the coordinator composites, which
     * also takes any number of workers (after a loss). */
    int all = 1;
    for (int k = 0; k < p; k++)
      all &= ce->w[ids[k]].can_swap;
    ce->fr->swapping = may_swap && all && !ce->swap_broken && sw_bswap_rounds(p) >= 0 &&
                   ce->fr->f.height >= p;
    double *lc = malloc(e->layers * sizeof *lc);
    if (lc == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    sw_partition_layer_costs(e, &ce->fr->f, ce->fr->place, substeps, lc);
    /* The split runs in ray order (nearest the eye first): position k is
     * the range of unit-order index rev ? p - 1 - k : k. */
    const int rev = ce->fr->f.k_step < 0;
    double sray[SW_CENGINE_MAX_WORKERS];
    sw_strip ray[SW_CENGINE_MAX_WORKERS];
    for (int k = 0; k < p; k++)
      sray[k] = speed[(rev ? p - 1 - k : k)];
    int err = sw_partition_slices(ray, p, (int)e->layers, ce->fr->f.k_step, lc, sray);
    double work[SW_CENGINE_MAX_WORKERS];
    if (!err) {
      for (int k = 0; k < p; k++)
        parts[(rev ? p - 1 - k : k)] = ray[k];
      sw__stick(ce, e, 1, ids, p, speed, lc, (int)e->layers, parts);
      for (int k = 0; k < p; k++) {
        work[k] = 0.0;
        for (int l = parts[k].v0; l < parts[k].v1; l++)
          work[k] += lc[l];
      }
    }
    free(lc);
    if (err)
      return sw_diag_set(diag, err, "cluster: slice partition over %d workers failed", p);
    /* Swapping, rank k renders the k-th range from the eye (even an empty
     * one: it still swaps) and answers with the region it owns after the
     * last round; else each non-empty range is a partial over the whole
     * image, composited here (position 0 nearest the eye). */
    const int m = ce->fr->swapping ? sw_bswap_rounds(p) : 0;
    ce->fr->nranks = ce->fr->swapping ? p : 0;
    for (int k = 0; k < p; k++) {
      const int i = (rev ? p - 1 - k : k);
      if (!ce->fr->swapping && parts[i].v1 <= parts[i].v0)
        continue;
      sw_strip reg = { 0, ce->fr->f.height };
      if (ce->fr->swapping) {
        ce->fr->ranks[k] = (uint32_t)ids[i];
        sw_bswap_region(&reg, p, ce->fr->f.height, k, m);
      }
      sw__strip *s = sw__cengine_add_strip(ce, reg.v0, reg.v1, ids[i]);
      if (s == NULL)
        return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
      s->mode = ce->fr->swapping ? SW_FRAME_SWAP : SW_FRAME_LAYERS;
      s->lo = parts[i].v0;
      s->hi = parts[i].v1;
      s->order = k;
      s->work = work[i];
    }
    return 0;
  }
  /* m2: cell rows j split by their cost over all layers. */
  size_t nj = e->n[1];
  double *rc = calloc(nj, sizeof *rc);
  if (rc == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  for (size_t l = 0; l < e->layers; l++)
    for (size_t j = 0; j < nj; j++) {
      const sw_enc_row *er = &e->rows[l * nj + j];
      rc[j] += (double)(er->ncols - er->nruns);
    }
  int err = sw_partition_weighted(parts, p, rc, (int)nj, speed);
  double work[SW_CENGINE_MAX_WORKERS];   /* each block's rows' samples, as divided */
  if (!err) {
    sw__stick(ce, e, 0, ids, p, speed, rc, (int)nj, parts);
    for (int k = 0; k < p; k++) {
      work[k] = 0.0;
      for (int j = parts[k].v0; j < parts[k].v1; j++)
        work[k] += rc[j];
    }
  }
  free(rc);
  if (err)
    return sw_diag_set(diag, err, "cluster: volume partition over %d workers failed", p);
  int order[SW_CENGINE_MAX_WORKERS];
  sw_partition_volume_order(order, p, &ce->fr->f);
  for (int k = 0; k < p; k++) {
    int w = order[k];   /* k-th nearest the eye */
    if (parts[w].v1 <= parts[w].v0)
      continue;
    sw_strip sv;
    sw_partition_volume_strip(&sv, e, &ce->fr->f, ce->fr->place, substeps, parts[w].v0, parts[w].v1);
    if (sv.v1 <= sv.v0)
      continue;   /* its rows are seen by no ray */
    sw__strip *s = sw__cengine_add_strip(ce, sv.v0, sv.v1, ids[w]);
    if (s == NULL)
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    s->mode = SW_FRAME_ROWS;
    s->lo = parts[w].v0;
    s->hi = parts[w].v1;
    s->order = k;
    s->work = work[w];
  }
  return 0;
}

int
sw__cengine_partial(const sw_cengine *ce)
{
  return ce->method == SW_PARTITION_M1 || ce->method == SW_PARTITION_M2;
}

/* A swap that cannot complete: its strips are given up (a late copy is
 * ignored) and the frame is planned again over the live workers with the
 * coordinator compositing.  A FRAME with the same id tells each worker to
 * stop waiting for its partners. */
int
sw__cengine_swap_abandon(sw_cengine *ce, sw_diag *diag)
{
  for (int i = 0; i < ce->fr->nstrips; i++) {
    sw__strip *s = &ce->fr->strips[i];
    if (s->done)
      continue;
    s->done = 1;
    s->sent = 1;
    ce->fr->remaining--;
  }
  /* Only strips that came back are worth keeping in the image: with the
   * new plan every scanline is composited again. */
  memset(ce->fr->inter, 0, (size_t)ce->fr->f.width * (size_t)ce->fr->f.height *
                           (size_t)sw_renderer_classifier(ce->r)->channels * sizeof(float));
  int keep = ce->fr->nstrips;
  int err = sw__cengine_plan_partial(ce, 0, diag);
  /* The abandoned strips stay listed (owner kept) so their late copies are
   * recognised and ignored, but they are no longer partials to composite. */
  for (int i = 0; i < keep; i++)
    ce->fr->strips[i].order = -1;
  return err;
}

/* The frame in flight that swaps (m1 keeps one frame in flight), or NULL. */
static sw__cframe *
sw__swap_frame(const sw_cengine *ce)
{
  for (int i = 0; i < ce->nflight; i++)
    if (ce->flight[i]->active && ce->flight[i]->swapping)
      return ce->flight[i];
  return NULL;
}

int
sw_cengine_swap_failed(sw_cengine *ce, sw_diag *diag)
{
  int counted = sw__swap_frame(ce) != NULL;
  int err = sw_cengine_swap_abandon(ce, diag);
  if (counted && ++ce->swap_fails >= SW_CENGINE_SWAP_TRIES)
    ce->swap_broken = 1;
  return err;
}

int
sw_cengine_swap_off(const sw_cengine *ce)
{
  return ce->swap_broken;
}

int
sw_cengine_swap_abandon(sw_cengine *ce, sw_diag *diag)
{
  sw__cframe *F = sw__swap_frame(ce);
  if (F == NULL)
    return 0;
  ce->fr = F;
  return sw__cengine_swap_abandon(ce, diag);
}

int
sw_cengine_swapping(const sw_cengine *ce)
{
  return sw__swap_frame(ce) != NULL;
}

void
sw_cengine_set_can_swap(sw_cengine *ce, int id, int can)
{
  if (id >= 0 && id < ce->nworkers)
    ce->w[id].can_swap = can != 0;
}
