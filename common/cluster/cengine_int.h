/* cengine_int.h: what cengine.c and its companions below share:
 * the engine's state (private; sw_cengine.h is the interface).
 *
 *   cengine.c        creating the engine, workers, planning a frame's
 *                    sheared strips, the messages, re-issue, finish
 *   cengine_strip.c  STRIPs that come back: matched, merged, timed, and the
 *                    final pixels warped as their rows come
 *   cengine_tau.c    where a frame's samples were really composited, for
 *                    the next frames' costs
 *   cengine_speed.c  the worker-speed bookkeeping: each frame's timings
 *                    folded into a windowed rate (sw_speed.h) and a factor
 *                    for the kind of work (the axis), late strips still
 *                    measured
 *   cengine_swap.c   m1/m2 partial planning and m1's binary-swap state
 *   cengine_prefetch.c  the other axes' rows, ahead of need
 *   cengine_band.c   BANDs: strips the workers warped into their bands of
 *                    the final image, and the seams between them
 *   cengine_link.c   what a worker's link costs: its strips' level
 *   cengine_cost.c   a strip's cost: its terms' coefficients measured on
 *                    this renderer, in a thread of their own, from an
 *                    axis's second frame
 */
#ifndef SW_CENGINE_INT_H
#define SW_CENGINE_INT_H

#include "sw_cengine.h"
#include "sw_planes.h"
#include "sw_rowplan.h"
#include "sw_rowz.h"
#include "sw_speed.h"

typedef struct {
  int v0, v1;
  int owner;      /* worker slot, -1 while unassigned */
  int sent;       /* its FRAME went to the owner */
  int done;       /* arrived, replaced (lost owner), or every scanline covered */
  int arrived;    /* its STRIP came back (its timing is known) */
  int reissued;   /* its uncovered scanlines were planned again over others */
  int merged;     /* scanlines merged from it (first copy of each) */
  double ms;
  uint64_t samples;
  /* m1/m2 partial images: */
  int mode;       /* sw_frame_mode */
  int lo, hi;     /* layer or cell-row range */
  int order;      /* compositing position, 0 nearest the eye */
  uint64_t seq;   /* when its FRAME was queued: a worker answers in that order */
  float *part;    /* (v1 - v0) * width * (channels + 1): colour, then A */
  size_t part_cap;
  double work;    /* m1: the samples of its layers, m2: of its cell rows (sheared: see cost) */
} sw__strip;

typedef struct {
  int alive;
  int can_swap;      /* its peer listener is known (m1's binary swap) */
  double speed;      /* what plans and deadlines use: general times the kind's factor */
  /* The sustained rate (sw_speed.h): each frame's sample is the cost its
   * strips took per wall ms (late copies included), the cost divided by
   * the kind's factor; the calibration only seeds it until the first. */
  sw_speed est;
  double general;    /* sw_speed_get(&est) (or the seed): all kinds of work */
  double fcost, fms;   /* the frame being measured */
  int fn;              /* its strips */
  /* The same strips' costs each over its axis's kind factor when it came
   * (general units), and their ms: with frames in flight a worker's strips
   * between two folds can be of frames of two axes, whose costs are in
   * each axis's own units (50x apart on cthead's lab orbit). */
  double fgen, fgen_ms;
  /* The fixed part of its strips' time, in units of `general` (sw_speed.h's
   * sw_fixed): the split gives it equal finishing times
   * (sw_cengine_split_speed, sw_partition_fixed_speeds). */
  sw_fixed fix;
  int fkind;           /* the axis of its strips so far, SW__KIND_MIXED for more than one */
  double share;        /* the cores its quota allowed at its last strip, 0: none */
  double acpu, awall;  /* its strips' CPU and wall ms, decayed: the share of a core it gets */
  double avail_hi;     /* that share before its quota last went down, 0: none */
  double link;       /* bytes per ms its link takes (sw_cengine_set_link), 0: unknown */
  /* Its STRIPs (cengine_link.c), decayed sums: raw and wire bytes and our
   * ms decoding and merging them, of those that came deflated (z) and
   * stored (s), raw bytes and its render ms of all (r), raw bytes and the
   * bytes they take or would take run-coded of all (u); and whether its
   * FRAMEs ask for them stored. */
  double zraw, zwire, zms, sraw, sms, rraw, rms, uraw, uwire;
  /* The link back, from its STRIPs' arrival (sw_cengine_strip_arrival):
   * the rates (bytes per ms) of the last SW__ARRIVALS, a ring. */
#define SW__ARRIVALS 5
  double brate[SW__ARRIVALS];
  int nbrate, bnext;
  int stored;
  double held;       /* the speed its share was last planned with (the dead band), 0: none */
  sw_rowplan rows;   /* the encoding rows it holds */
} sw__cworker;

/* m1/m2: a partition of units (layers or cell rows) in unit order, u[i]
 * worker ids[i]'s, over n workers (0: none). */
typedef struct {
  int n;
  int ids[SW_CENGINE_MAX_WORKERS];
  sw_strip u[SW_CENGINE_MAX_WORKERS];
} sw__units;

/* A strip of the previous frame that had not come back when it completed
 * (its scanlines were re-issued): its time, when it comes, is still the
 * owner's rate. */
typedef struct {
  uint32_t frame;
  int owner, v0, v1;
  int axis;     /* its frame's: the units of its cost */
  double cost;
} sw__late;

/* One frame: its factorization, plan, strips and intermediate image.  The
 * engine keeps up to SW_CENGINE_MAX_DEPTH of them in flight (pipelined
 * frames), and the last one finished, which the report calls describe. */
typedef struct sw__cframe {
  uint32_t frame_id;
  uint32_t stamp;              /* ce->frames when it began (sw_rowplan_frame.stamp) */
  sw_view view;
  sw_factor f;
  const sw_encoding *enc;
  sw_slice_place *place;
  size_t place_cap;
  double *cost;      /* m4: the footprint, which pf copies */
  size_t cost_cap;
  double cost_units; /* ce->cost_units[axis] when it was planned */
  double tau_mean;   /* its costs' samples weighed (cengine_tau.c): the composited
                        share they count at 1, else 0 */
  sw_planes_frame pf;   /* its planes: the cost of scanlines, the rows of strips */
  float *inter;
  size_t inter_cap;
  sw__strip *strips;
  int nstrips, strip_cap, remaining;
  int active;
  int orphan;        /* scanlines lost with the last worker: the caller renders it */
  /* Sheared methods: which scanlines have been merged (first copy wins). */
  uint8_t *covered;
  size_t covered_cap;
  /* m1: this frame swaps among the workers (ranks in order). */
  int swapping;
  uint32_t ranks[SW_CENGINE_MAX_WORKERS];
  int nranks;
  /* Warped as its scanlines came (sw_cengine_opts.warp_early): the final
   * image, and its rows not yet warped at all. */
  sw_image *img;
  int warp_ready;    /* img is this frame's and every pixel ready so far is warped */
  int outside_done;  /* with warp_ready: the pixels reading no row are */
  double warp_ms;    /* spent on that */
  /* Its workers warp their bands (sw_cengine_opts.bands; sheared only):
   * which intermediate rows are in inter (the strips' border rows), and
   * which first rows r (index r + 1, r in [-1, height - 1]) have their
   * pixels in img. */
  int bands;
  uint8_t *rowin, *warped;
  size_t rowin_cap, warped_cap;
  /* The speed model's record of it (sw_cengine_speed_record). */
  sw_cengine_speed_rec rec[SW_CENGINE_MAX_WORKERS];
  double planned;    /* the planned cost of every worker */
} sw__cframe;

struct sw_cengine {
  sw_renderer *r;
  sw_partition_method method;
  sw_cengine_opts o;
  size_t emitted;              /* bytes o.emit took in this sw_cengine_messages call */
  const sw_encoding *encs[3];  /* the axes planned so far */
  uint32_t frames;             /* frames begun, the stamp of the current one */
  sw__cworker w[SW_CENGINE_MAX_WORKERS];
  int nworkers;
  /* Frames: fr is the one being worked on (and the one the report calls
   * describe); flight[] the frames in flight, oldest first. */
  sw__cframe *fr;
  sw__cframe slot[SW_CENGINE_MAX_DEPTH + 1];
  sw__cframe *flight[SW_CENGINE_MAX_DEPTH];
  int nflight, depth;
  sw_planes_axis pax[3];       /* per axis planned: prefix sums over its rows */
  sw_cost_model cost[3];       /* per axis: a strip's cost (cengine_cost.c) */
  int cost_due[3];             /* its fit is to start at the axis's next frame */
  /* Per axis: its cost's units over samples' (a frame's cost by the model
   * over its samples, on the frame the fit measured): 1 for samples. */
  double cost_units[3];
  struct sw__cost_job *cost_job;   /* the fit running in its thread, or NULL */
  /* Per axis: where its last measured frame's samples were composited
   * (cengine_tau.c), that frame's view and height (tau[].n == 0: none). */
  sw_planes_tau tau[3];
  sw_view tau_view[3];
  int tau_height[3];
  double tau_mean[3];   /* its frame's composited share of its counted samples */
  sw_rowspan *spans;           /* a worker's strips' rows, one interval a layer */
  size_t spans_cap;
  uint32_t *index, *dropped;   /* rows to send, to drop */
  size_t need_cap;
  /* m1: swapping has failed once this session (the coordinator composites
   * from then on). */
  int swap_broken;
  uint64_t seq;      /* FRAMEs queued so far (sw__strip.seq) */
  int swap_fails;    /* swapping frames in a row that a worker could not reach another in */
  sw__late *late;
  int nlate, late_cap;
  sw_rowz rowz;      /* the rows deflated once, for every worker */
  double warp_total_ms;   /* spent warping as strips came, every frame */
  uint64_t shares_held;   /* frames planned with the shares held (the dead band) */
  /* The kind of work (cengine_speed.c): per principal axis, the last
   * frames' rates over the workers' general speeds (the workers' costs
   * over their ms times those speeds), common to all workers; the
   * factor is their median. */
  double kind[3][SW_CENGINE_KINDS];
  int nkind[3];
  /* m1/m2 (cengine_swap.c): per axis, the last frame's partition, units
   * (layers or cell rows) in unit order, units[a].ids[i] holding u[i]; n
   * workers, 0: none yet.  Kept while it balances within SW__STICK of a new
   * one, so that equal workers do not chase the per-slab noise of their
   * speeds with rows sent again (issue 16). */
  sw__units units[3];
};

/* cengine_flight.c */
sw__cframe *sw__cengine_find(const sw_cengine *ce, uint32_t frame_id);  /* NULL if not in flight */
sw__cframe *sw__cengine_pop(sw_cengine *ce);   /* the oldest off the list; it stays readable */

/* cengine.c */
/* Sheared strips whose every scanline is merged are done. */
void sw__cengine_mark_covered(sw_cengine *ce);
sw__strip *sw__cengine_add_strip(sw_cengine *ce, int v0, int v1, int owner);

/* cengine_strip.c */
/* The strip of the selected frame worker id's answer m is for: 0 with *hit
 * (not done, the earliest sent), 1 for a copy of a strip whose scanlines
 * came first from others (its timing measured, nothing to merge), or an
 * error (a range not given to id). */
int sw__cengine_match(sw_cengine *ce, int id, const sw_msg_strip *m, sw__strip **hit,
                      sw_diag *diag);
/* Strip hit came back from worker id and was merged: its timing. */
void sw__cengine_arrived(sw_cengine *ce, int id, sw__strip *hit, const sw_msg_strip *m);
/* The selected frame's final pixels that read no row (once, at its first
 * strip). */
void sw__cengine_warp_outside(sw_cengine *ce);

/* cengine_link.c */
void sw__cengine_link_reset(sw_cengine *ce, int id);   /* a new worker in slot id */
/* Worker w's link, bytes per ms (sw_cengine_link): INFINITY on loopback,
 * 0 while unknown. */
double sw__cengine_link(const sw__cworker *w);
/* A frame's whole split over workers ids (p, by weight: the speeds, or
 * with a fixed time per strip sw_partition_fixed_speeds' weights): weight[]
 * becomes the weights the shares were last planned with when moving them
 * would gain less than the link time of the rows it sends (the dead band);
 * otherwise those are set to weight[].  A worker's planned time is
 * fixed_ms[k] (NULL: 0) plus its cost over rate[k].  When it weighed the
 * two, *have is 1 and split[] (p of them, over the frame's scanlines) is
 * the weighted split at the weights it leaves in weight[], so the plan
 * need not split again. */
int sw__cengine_hold_shares(sw_cengine *ce, const int *ids, double *weight, const double *rate,
                            const double *fixed_ms, int p, sw_strip *split, int *have,
                            sw_diag *diag);
/* cengine_tau.c */
/* The selected frame's samples weighed by its axis's last measured frame,
 * when the view is near that one's (else as counted). */
void sw__cengine_tau_plan(sw_cengine *ce);
/* The selected frame, finished: where its strips' samples were composited
 * becomes its axis's, when every scanline came back once. */
void sw__cengine_tau_measure(sw_cengine *ce);
/* The cost of the selected frame's scanlines [v0, v1) that worker id's
 * strip reports composited `samples` of: its planned cost with its own
 * composited samples in place of the weighed estimate (the speed sample's
 * cost), or `cost` when the frame's samples were not weighed. */
double sw__cengine_tau_cost(const sw_cengine *ce, int v0, int v1, double cost, uint64_t samples);
/* cengine_cost.c */
/* At the start of a frame of view on axis (its encoding enc built; first:
 * the encoding's first frame): a fit that has finished becomes its axis's
 * cost (and the kind factor moves to its units); a fit due on this axis
 * starts in its thread, from the second frame, when none is running.
 * Never fails: a fit that cannot run leaves samples. */
void sw__cengine_cost_frame(sw_cengine *ce, const sw_view *view, int axis,
                            const sw_encoding *enc, int first);
/* The encoding of axis changed: its cost is samples again, its fit due. */
void sw__cengine_cost_reset(sw_cengine *ce, int axis);
/* The fit's thread stopped and joined (sw_cengine_free). */
void sw__cengine_cost_stop(sw_cengine *ce);
/* A cost of the frame being worked on (ce->fr) in its axis's units now. */
double sw__cengine_cost_now(const sw_cengine *ce, double cost);

/* cengine_band.c */
/* The selected frame's band bookkeeping, cleared. */
int sw__cengine_bands_begin(sw_cengine *ce, sw_diag *diag);

/* cengine_speed.c */
/* One strip's timing: cost in ms of its render's wall time on the worker's
 * clock, and what the worker reported of its CPU quota (cpu_ms, cpu_share
 * of sw_msg_strip; 0: none). */
void sw__cengine_measure(sw_cengine *ce, int id, double cost, double ms, double cpu_ms,
                         double cpu_share);
void sw__cengine_fold_rates(sw_cengine *ce);
/* The frame just planned: each worker's planned cost and speed, for its record. */
void sw__cengine_note_plan(sw_cengine *ce);
/* A line to SHEARWARP_SPEED_TRACE's file, if set (cengine_speed.c). */
void sw__cengine_trace(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* Weighted: the split's weights of workers ids (p, at speed) over
 * scanlines [v0, v1): equal finishing times with their fixed time per strip
 * (sw_cengine_split_speed, sw_partition_fixed_speeds: the speeds while none
 * is known or the option is off), and for a frame's whole split (`whole`)
 * the dead band's (sw__cengine_hold_shares: then *have may be 1, with
 * the split in split[]). */
int sw__cengine_weigh(sw_cengine *ce, const int *ids, const double *speed, int p, int v0, int v1,
                      int whole, double *weight, sw_strip *split, int *have, sw_diag *diag);
/* Every worker's speed (what plans and deadlines use) for work of this axis. */
void sw__cengine_speeds_for(sw_cengine *ce, int axis);
/* Whether rows not deflated yet go to worker id stored: its link takes
 * them faster than the coordinator deflates them. */
int sw__cengine_store(const sw_cengine *ce, int id);
int sw__cengine_keep_late(sw_cengine *ce);

/* cengine_swap.c */
int sw__cengine_partial(const sw_cengine *ce);
int sw__cengine_plan_partial(sw_cengine *ce, int may_swap, sw_diag *diag);
int sw__cengine_swap_abandon(sw_cengine *ce, sw_diag *diag);

#endif
