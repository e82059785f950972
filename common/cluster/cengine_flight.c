/* cengine_flight.c: the coordinator engine's frames in flight (see
 * sw_cengine.h): the pipeline's depth, finding, selecting and retiring a
 * frame, and what the frame report reads of the selected one.  Planning,
 * sending and merging stay in cengine.c. */
#include "cengine_int.h"

#include <string.h>

int
sw_cengine_set_depth(sw_cengine *ce, int depth)
{
  if (depth < 1)
    depth = 1;
  if (depth > SW_CENGINE_MAX_DEPTH)
    depth = SW_CENGINE_MAX_DEPTH;
  if (ce->method == SW_PARTITION_M1)
    depth = 1;
  if (depth >= ce->nflight)
    ce->depth = depth;
  return ce->depth;
}

int
sw_cengine_in_flight(const sw_cengine *ce)
{
  return ce->nflight;
}

sw__cframe *
sw__cengine_find(const sw_cengine *ce, uint32_t frame_id)
{
  for (int i = 0; i < ce->nflight; i++)
    if (ce->flight[i]->frame_id == frame_id)
      return ce->flight[i];
  return NULL;
}

int
sw_cengine_is_in_flight(const sw_cengine *ce, uint32_t frame_id)
{
  return sw__cengine_find(ce, frame_id) != NULL;
}

int
sw_cengine_ready(const sw_cengine *ce)
{
  if (ce->nflight == 0)
    return 0;
  const sw__cframe *F = ce->flight[0];
  if (F->orphan)
    return -1;
  return F->remaining == 0;
}

/* Takes the oldest frame in flight off the list (it stays readable). */
sw__cframe *
sw__cengine_pop(sw_cengine *ce)
{
  sw__cframe *F = ce->flight[0];
  memmove(ce->flight, ce->flight + 1, (size_t)(ce->nflight - 1) * sizeof *ce->flight);
  ce->nflight--;
  F->active = 0;
  return F;
}

void
sw_cengine_skip(sw_cengine *ce)
{
  if (ce->nflight > 0)
    ce->fr = sw__cengine_pop(ce);
}

void
sw_cengine_abandon(sw_cengine *ce)
{
  while (ce->nflight > 0)
    ce->fr = sw__cengine_pop(ce);
}

int
sw_cengine_select(sw_cengine *ce, uint32_t frame_id)
{
  sw__cframe *F = sw__cengine_find(ce, frame_id);
  if (F == NULL && ce->fr->frame_id == frame_id)
    F = ce->fr;
  if (F == NULL)
    return -1;
  ce->fr = F;
  return 0;
}

uint32_t
sw_cengine_frame_id(const sw_cengine *ce)
{
  return ce->fr->frame_id;
}

double
sw_cengine_warp_ms(const sw_cengine *ce)
{
  return ce->fr->warp_ms;
}

double
sw_cengine_warp_total_ms(const sw_cengine *ce)
{
  return ce->warp_total_ms;
}

int
sw_cengine_owed(const sw_cengine *ce, int id)
{
  int n = 0;
  for (int i = 0; i < ce->fr->nstrips; i++) {
    const sw__strip *s = &ce->fr->strips[i];
    n += s->owner == id && s->sent && !s->arrived;
  }
  return n;
}

uint64_t
sw_cengine_rows_deflated(const sw_cengine *ce)
{
  return ce->rowz.deflated;
}

int
sw_cengine_strip_count(const sw_cengine *ce)
{
  return ce->fr->nstrips;
}

void
sw_cengine_strip_info(const sw_cengine *ce, int i, int *v0, int *v1, int *owner, double *ms,
                      uint64_t *samples)
{
  const sw__strip *s = &ce->fr->strips[i];
  *v0 = s->v0;
  *v1 = s->v1;
  *owner = s->owner;
  *ms = s->ms;
  *samples = s->samples;
}

int
sw_cengine_strip_merged(const sw_cengine *ce, int i)
{
  return i >= 0 && i < ce->fr->nstrips ? ce->fr->strips[i].merged : 0;
}

int
sw_cengine_reissued(const sw_cengine *ce, int id)
{
  int n = 0;
  for (int i = 0; i < ce->fr->nstrips; i++)
    n += ce->fr->strips[i].owner == id && ce->fr->strips[i].reissued;
  return n;
}

double
sw_cengine_strip_cost(const sw_cengine *ce, int i)
{
  const sw__strip *s = &ce->fr->strips[i];
  if (s->mode != SW_FRAME_SHEARED)
    return s->work;
  return sw_planes_cost(&ce->fr->pf, s->v0, s->v1);
}

