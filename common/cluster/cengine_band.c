/* cengine_band.c: the coordinator's side of the bands (sw_cengine.h,
 * sw_cengine_opts.bands): each worker warped its strip into its band of
 * the final image (sw_band.h); here its pixels are written in place, its
 * border rows kept in the intermediate image, and the seams between two
 * strips (the pixels whose footprint starts on one strip's last row and
 * ends on the next one's first) are warped once both rows are in.
 *
 * Why every pixel is warped when every scanline is covered: take a
 * pixel's rows r and r + 1.  If one band that came holds both, its worker
 * warped the pixel.  Otherwise r is the last row of a band that came and
 * r + 1 the first of another, both border rows, and whichever came second
 * warps the seam.  Bands that overlap (a re-issued piece) write the same
 * values: every pixel of a band is the serial warp's. */
#include "cengine_int.h"

#include <string.h>

#include "sw_band.h"
#include "sw_now.h"

int
sw__cengine_bands_begin(sw_cengine *ce, sw_diag *diag)
{
  sw__cframe *F = ce->fr;
  const size_t H = (size_t)F->f.height;
  if (sw_grow((void **)&F->rowin, &F->rowin_cap, H, 1) ||
      sw_grow((void **)&F->warped, &F->warped_cap, H + 1, 1))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  memset(F->rowin, 0, H);
  memset(F->warped, 0, H + 1);
  return 0;
}

/* The seam of first row r (both its rows inside the image), if not warped
 * yet and both rows are in. */
static void
sw__seam(sw_cengine *ce, long r, int ch)
{
  sw__cframe *F = ce->fr;
  if (r < 0 || r + 1 >= F->f.height || F->warped[r + 1] || !F->rowin[r] || !F->rowin[r + 1])
    return;
  sw_warp_rows_reading(&F->f, F->inter, ch, F->img, 0, F->img->height, r, r);
  F->warped[r + 1] = 1;
}

/* Each row's run of m inside the band [lo, hi] of that row. */
static int
sw__check_runs(const sw__cframe *F, const sw_msg_band *m, long lo, long hi, sw_diag *diag)
{
  for (uint32_t y = m->y0; y < m->y1; y++) {
    const sw_band_run *q = &m->runs[y - m->y0];
    if (q->x1 <= q->x0)
      continue;
    int a, b;
    sw_band_span(&F->f, F->img->width, (int)y, lo, hi, &a, &b);
    if ((int)q->x0 < a || (int)q->x1 > b)
      return sw_diag_set(diag, SW_EPROTO,
                         "cluster: band of [%u, %u): final row %u pixels [%u, %u) are not in "
                         "its band [%d, %d)", m->strip.v0, m->strip.v1, y, q->x0, q->x1, a, b);
  }
  return 0;
}

int
sw_cengine_band(sw_cengine *ce, int id, uint32_t frame_id, const sw_msg_band *m, sw_diag *diag)
{
  sw__cframe *F = sw__cengine_find(ce, frame_id);
  if (F == NULL)
    return sw_diag_set(diag, SW_EPROTO, "cluster: band for frame %u, which is not in flight",
                       frame_id);
  ce->fr = F;
  if (!F->bands)
    return sw_diag_set(diag, SW_EPROTO, "cluster: a BAND for frame %u, which asked for strips",
                       frame_id);
  const int ch = sw_renderer_classifier(ce->r)->channels;
  const sw_msg_strip *s = &m->strip;
  if ((int)s->width != F->f.width || s->channels != ch || (int)m->image_width != F->img->width ||
      (int)m->image_height != F->img->height || (int)s->v1 > F->f.height)
    return sw_diag_set(diag, SW_EPROTO,
                       "cluster: band [%u, %u) of %ux%d channels into %ux%u, the frame is "
                       "%d scanlines of %dx%d into %dx%d",
                       s->v0, s->v1, s->width, s->channels, m->image_width, m->image_height,
                       F->f.height, F->f.width, ch, F->img->width, F->img->height);
  sw__strip *hit;
  int r = sw__cengine_match(ce, id, s, &hit, diag);
  if (r != 0)
    return r < 0 ? r : F->remaining == 0;
  const int v0 = hit->v0, v1 = hit->v1, H = F->f.height;
  long lo, hi;
  sw_band_rows(v0, v1, H, &lo, &hi);
  int err = sw__check_runs(F, m, lo, hi, diag);
  if (err)
    return err;
  if (!F->outside_done)
    sw__cengine_warp_outside(ce);
  /* The band's pixels: the run sent, zeros for the rest of the band. */
  sw_image *img = F->img;
  const size_t pch = (size_t)ch * sizeof(float);
  const float *src = m->pixels;
  if (lo <= hi) {
    for (int y = 0; y < img->height; y++) {
      int a, b;
      sw_band_span(&F->f, img->width, y, lo, hi, &a, &b);
      if (b <= a)
        continue;
      int x0 = a, x1 = a;
      if ((uint32_t)y >= m->y0 && (uint32_t)y < m->y1 &&
          m->runs[y - m->y0].x1 > m->runs[y - m->y0].x0) {
        x0 = (int)m->runs[y - m->y0].x0;
        x1 = (int)m->runs[y - m->y0].x1;
      }
      float *row = img->px + (size_t)y * (size_t)img->width * (size_t)ch;
      memset(row + (size_t)a * (size_t)ch, 0, (size_t)(x0 - a) * pch);
      memcpy(row + (size_t)x0 * (size_t)ch, src, (size_t)(x1 - x0) * pch);
      memset(row + (size_t)x1 * (size_t)ch, 0, (size_t)(b - x1) * pch);
      src += (size_t)(x1 - x0) * (size_t)ch;
    }
    for (long k = lo; k <= hi; k++)
      F->warped[k + 1] = 1;
  }
  /* Its border rows, for the seams. */
  const size_t row = (size_t)F->f.width * (size_t)ch;
  memcpy(F->inter + (size_t)v0 * row, m->border, row * sizeof(float));
  F->rowin[v0] = 1;
  if (v1 - v0 > 1) {
    memcpy(F->inter + (size_t)(v1 - 1) * row, m->border + row, row * sizeof(float));
    F->rowin[v1 - 1] = 1;
  }
  for (int v = v0; v < v1; v++)
    if (!F->covered[v]) {
      F->covered[v] = 1;
      hit->merged++;
    }
  double t0 = sw_now_ms();
  sw__seam(ce, (long)v0 - 1, ch);
  sw__seam(ce, (long)v1 - 1, ch);
  double dt = sw_now_ms() - t0;
  F->warp_ms += dt;
  ce->warp_total_ms += dt;
  sw__cengine_mark_covered(ce);
  sw__cengine_arrived(ce, id, hit, s);
  return F->remaining == 0;
}
