/* sw_bswap.h: m1's binary-swap schedule (bswap.c).
 *
 * Socket-free arithmetic: which partner a worker meets in each round, which
 * of the two is in front, and which rows each keeps and sends.  The worker's
 * engine (sw_wengine.h) runs the rounds over its peer connections; the
 * coordinator's (sw_cengine.h) uses sw_bswap_region to know which rows each
 * worker's final STRIP covers.  Nothing here allocates.
 */
#ifndef SW_BSWAP_H
#define SW_BSWAP_H

#include "sw_partition.h"

/* Binary swap among p = 2^m workers, worker w holding slice range w (0 the
 * front).  In round r (0 <= r < m) w exchanges with partner w ^ (1 << r):
 * both split their current region (the same rows) in halves, the worker whose
 * bit r is 0 keeps the first half and is the front (its group of layers is
 * nearer the eye), the other keeps the second; each sends the half it does
 * not keep and composites the half it receives with its own, in that order.
 * After m rounds worker w owns region bitreverse(w) of p, disjoint. */
typedef struct sw_bswap_step {
  int partner;
  int front;       /* 1: w's partial goes over the partner's */
  sw_strip keep;   /* rows w keeps and composites this round */
  sw_strip send;   /* rows w sends to the partner */
} sw_bswap_step;

/* m for p = 2^m, or SW_EINVAL when p is not a power of two. */
int sw_bswap_rounds(int p);
/* Round r's step for worker w over an image of height rows; SW_EINVAL for a
 * bad p, w or r. */
int sw_bswap_step_at(sw_bswap_step *out, int p, int height, int w, int r);
/* w's region after `rounds` rounds (0: the whole image). */
int sw_bswap_region(sw_strip *out, int p, int height, int w, int rounds);

#endif
