/* bswap.c: m1's binary-swap schedule (sw_bswap.h): for each worker and
 * round, its partner, whether it is the front, and the rows it keeps and
 * sends.  Pure arithmetic on strips; the workers' engine (wengine.c) runs
 * the rounds and the coordinator (cengine.c) knows each worker's region.
 */
#include "sw_bswap.h"

#include "sw_error.h"

int
sw_bswap_rounds(int p)
{
  if (p < 1 || (p & (p - 1)) != 0)
    return SW_EINVAL;
  int m = 0;
  while ((1 << m) < p)
    m++;
  return m;
}

int
sw_bswap_region(sw_strip *out, int p, int height, int w, int rounds)
{
  int m = sw_bswap_rounds(p);
  if (m < 0 || w < 0 || w >= p || rounds < 0 || rounds > m || height < 0)
    return SW_EINVAL;
  int lo = 0, hi = height;
  for (int r = 0; r < rounds; r++) {
    int mid = lo + (hi - lo) / 2;
    if ((w >> r) & 1)
      lo = mid;
    else
      hi = mid;
  }
  *out = (sw_strip){ lo, hi };
  return 0;
}

int
sw_bswap_step_at(sw_bswap_step *out, int p, int height, int w, int r)
{
  int m = sw_bswap_rounds(p);
  sw_strip reg;
  if (m < 0 || r < 0 || r >= m || sw_bswap_region(&reg, p, height, w, r) != 0)
    return SW_EINVAL;
  int mid = reg.v0 + (reg.v1 - reg.v0) / 2;
  sw_strip first = { reg.v0, mid }, second = { mid, reg.v1 };
  out->partner = w ^ (1 << r);
  out->front = !((w >> r) & 1);
  out->keep = out->front ? first : second;
  out->send = out->front ? second : first;
  return 0;
}
