/* sw_cengine.h: the coordinator's side of a cluster frame, independent of
 * any transport.
 *
 * The engine factors each view with the serial renderer's own code,
 * partitions the intermediate image into strips over the workers that are
 * alive (sheared partitions: m3 equal, m4 the paper's equal footprint area,
 * weighted by measured cost against measured speed), tells each worker the
 * encoding rows it lacks and those it may drop (sw_rowplan.h: it keeps what
 * its strips need plus a bounded cache) and its strips, merges
 * the strips that come back and warps the result.  When a worker is lost,
 * its strips that have not come back are planned again over the others; a
 * straggler's are planned again too (sw_cengine_reissue) while it keeps
 * its own; the first copy of each scanline to arrive wins, so a frame
 * always completes with the same image.  Several frames may be in flight
 * (pipelined, below), and each final pixel is warped as soon as the
 * scanlines it reads are in.  The libuv coordinator drives it;
 * the tests drive it directly.
 */
#ifndef SW_CENGINE_H
#define SW_CENGINE_H

#include <stdint.h>

#include "sw_cost.h"
#include "sw_partition.h"
#include "sw_proto.h"
#include "sw_renderer.h"

typedef struct sw_cengine sw_cengine;

#define SW_CENGINE_MAX_WORKERS 256
/* sw_cengine_opts.bands: 0 the coordinator warps, 1 the workers warp their bands. */
#define SW_CENGINE_BANDS_AUTO 2
/* The default row_cache: 128 MiB. */
#define SW_CENGINE_ROW_CACHE ((size_t)128 << 20)

/* Settings; zero means the default. */
typedef struct sw_cengine_opts {
  /* A worker keeps the encoding rows its strips of the current frame read,
   * and at most this many bytes (sw_encoding_row_bytes) of rows no strip of
   * the current frame needs, kept in case a later view needs them again.
   * Past it, the rows needed longest ago are dropped (DROP_ROWS), down to
   * 3/4 of it.  0: SW_CENGINE_ROW_CACHE; SIZE_MAX: never drop; 1: keep
   * only what the current frame needs. */
  size_t row_cache;
  /* Each encoding row is deflated once and its bytes reused for every
   * worker and frame that is sent it (sw_rowz.h), at most this many bytes
   * of them kept.  0: SW_ROWZ_CACHE (256 MiB). */
  size_t zrow_cache;
  /* Sheared methods warp each final pixel as soon as the scanlines it reads
   * have all been merged (sw_warp_span), so that little of the warp is left
   * when the last strip comes; 1: warp the whole image in sw_cengine_finish
   * instead, over the renderer's threads.  The image is the same. */
  int warp_late;
  /* Sheared methods: the workers warp their own bands of the final image
   * (FRAME flag SW_FRAME_BANDS, answered by BANDs, sw_band.h), and the
   * coordinator only writes their pixels in place and warps the seams
   * between strips from their border rows.  warp_late then does not apply.
   * The image is the same.  SW_CENGINE_BANDS_AUTO: bands for the frames
   * whose final image has no more pixels than their intermediate image
   * (what a BAND carries grows with the first, a STRIP with the second,
   * and so do the warps: measured, README "Workers warp their bands"). */
  int bands;
  /* When set, sw_cengine_messages calls it after each ROWS message of a
   * frame's rows but the last, with the worker's id and out: it may write
   * out's bytes to that worker and empty out, so that the rows go on the
   * link as they are encoded (sw_rowplan_frame.emit).  It must not drop the
   * worker or call the engine.  NULL: every message stays in out. */
  int (*emit)(void *arg, int id, sw_msgbuf *out);
  void *emit_arg;
  /* Weighted: a strip costs its samples alone, as before issue 11's cost
   * model (sw_cost.h); 0: samples, rows, runs and scanlines, their
   * coefficients measured on this renderer in a thread of their own from
   * an axis's second frame (samples until they land).
   * Also set by SHEARWARP_COST=samples in the environment. */
  int cost_samples;
  /* Weighted: 1 splits for equal finishing times with each worker's fixed
   * time per strip (sw_cengine_split_speed); 0 (the default) by speed
   * alone, as before issue 11's last round: on the lab the two were not
   * told apart at load 6-16 (README, issue 11).  Also set by
   * SHEARWARP_FIXED=on in the environment. */
  int fixed;
  /* Weighted: 1 also weighs each strip's samples by where the axis's last
   * measured frame really composited them (cengine_tau.c, sw_planes_tau),
   * while the view is within a few degrees of that frame's; 0 (the
   * default) plans on the fitted cost alone: on the lab its shares after
   * a quota change took longer to settle with it (README, issue 11).
   * Also set by SHEARWARP_TAU=on in the environment. */
  int tau;
} sw_cengine_opts;

/* The renderer r (owned by the caller, outliving the engine) supplies the
 * classifier, the encodings, the factorization and the warp.  Methods m3,
 * m4 and weighted merge strips (bit-identical to the serial renderer); m1
 * (slice partition) composites its partial images by binary swap among the
 * workers (below) or here, m2 (volume partition, overlapping strips) here,
 * with "over" in depth order; both agree with the serial renderer to 1e-6
 * when early ray termination is off (stop_alpha 1). */
int sw_cengine_create(sw_cengine **out, sw_renderer *r, sw_partition_method method,
                      const sw_cengine_opts *opts, sw_diag *diag);
void sw_cengine_free(sw_cengine *ce);   /* accepts NULL */

/* The SCENE message every worker gets first. */
int sw_cengine_scene(const sw_cengine *ce, sw_msgbuf *out, sw_diag *diag);

/* Workers, by slot id.  speed: samples per ms, <= 0 when not yet measured.
 * It only seeds the worker's speed (sw_cengine_set_speed too): from then on
 * each frame a worker rendered in gives one sample, the cost of its strips
 * (late copies included) and the wall ms they took it, and its speed is the
 * sustained rate over a window of its recent work (sw_speed.h: the sum of
 * the costs over the sum of the ms, about 200 ms of its time, with a change
 * detector that drops the older samples when the newest agree on another
 * level), taken when the frame finishes (sw_cengine_finish; a late copy
 * counts in the next one): a CPU quota's on/off stalls do not swing the
 * shares, a lasting change is followed within a few frames, and the plan,
 * the deadlines and the straggler rule all see the same speed through a
 * frame.  That general speed is scaled for the kind of work of the frame
 * (its principal axis: cengine_speed.c) by a factor common to the workers,
 * the median of the last SW_CENGINE_KINDS frames' of that axis. */
#define SW_CENGINE_KINDS 3
int sw_cengine_add_worker(sw_cengine *ce, double speed);
/* A lost worker: its unfinished strips of the current frame are planned
 * again over the others (sw_cengine_messages then has work for them). */
int sw_cengine_drop_worker(sw_cengine *ce, int id, sw_diag *diag);
/* A straggler (speculative re-execution): the scanlines of worker id's
 * unfinished strips that no copy has delivered yet are planned again over
 * the OTHER live workers, once per strip; id stays alive and its strips
 * still count.  Coverage is kept per scanline: whichever copy of a scanline
 * arrives first is merged and every later copy is ignored (the pieces have
 * other ranges than the original), so the image is the same whichever wins;
 * the frame completes when every scanline is covered.  Returns the number
 * of scanlines planned again (0: nothing to do, no other live worker, or a
 * partial method, m1/m2, which only the deadline covers), or an error
 * (negative). */
int sw_cengine_reissue(sw_cengine *ce, int id, sw_diag *diag);
/* Strips of worker id in the current frame that were re-issued. */
int sw_cengine_reissued(const sw_cengine *ce, int id);
int sw_cengine_alive(const sw_cengine *ce);
double sw_cengine_speed(const sw_cengine *ce, int id);
/* What the weighted split plans worker id with (issue 11), given the
 * speed it plans with (sw_cengine_speed, or for a worker not measured yet
 * the others' mean): the speed of the part of a strip's time proportional
 * to its cost (returned) and the fixed ms every strip takes besides
 * (*fixed_ms), from the fits of the workers' strips' times (sw_speed.h's
 * sw_fixed: their mean, the same code's fixed part in cost);
 * `rate` itself and 0 while no fixed part is known or sw_cengine_opts.fixed
 * is off.  The split is
 * sw_partition_weighted on sw_partition_fixed_speeds' weights of these. */
double sw_cengine_split_speed(const sw_cengine *ce, int id, double rate, double *fixed_ms);
void sw_cengine_set_speed(sw_cengine *ce, int id, double speed);

/* m1's binary swap.  A worker whose peer listener the transport knows can
 * swap; an m1 frame swaps among the workers when every live one can, their
 * number is a power of two and the image has a scanline per worker: each
 * gets a SW_FRAME_SWAP FRAME listing the ranks and answers with the region
 * it owns, which is merged as it is.  Otherwise (and after a loss, with any
 * number of workers) the coordinator composites the partials itself.
 * sw_cengine_swap_failed: a worker could not reach another; the current
 * frame (if swapping) is planned again with the coordinator compositing,
 * and after SW_CENGINE_SWAP_TRIES swapping frames in a row that failed so
 * (a firewall between the workers, not one peer lost) m1 does not swap
 * again: sw_cengine_swap_off then says so.  A worker lost mid-swap has its
 * frame planned again the same way (sw_cengine_drop_worker). */
#define SW_CENGINE_SWAP_TRIES 3
void sw_cengine_set_can_swap(sw_cengine *ce, int id, int can);
int sw_cengine_swap_failed(sw_cengine *ce, sw_diag *diag);
int sw_cengine_swap_off(const sw_cengine *ce);
/* The same for the current frame only (a swap stuck with every worker
 * still answering): m1 swaps again from the next frame. */
int sw_cengine_swap_abandon(sw_cengine *ce, sw_diag *diag);
int sw_cengine_swapping(const sw_cengine *ce);

/* Starts a frame: factors the view and partitions it over the live
 * workers.  With none alive the caller renders the frame itself. */
int sw_cengine_begin(sw_cengine *ce, const sw_view *view, uint32_t frame_id,
                     sw_diag *diag);
/* Appends to out what worker id must get now for the current frame: the
 * DROP_ROWS that keep its rows within the cache bound (opts.row_cache), the
 * ROWS it lacks, then a FRAME with its strips not yet sent (nothing when it
 * has none).  *bytes (if not NULL) is increased by what was appended. */
int sw_cengine_messages(sw_cengine *ce, int id, sw_msgbuf *out, size_t *bytes,
                        sw_diag *diag);
/* A STRIP from worker id: checked against the frame (id, range, width,
 * channels) and merged; updates the worker's speed.  Returns 1 when the
 * frame is complete, 0 when strips are still out, or an error (the caller
 * drops that worker).  A duplicate of a strip already merged is ignored. */
int sw_cengine_strip(sw_cengine *ce, int id, uint32_t frame_id,
                     const sw_msg_strip *s, sw_diag *diag);
/* A BAND from worker id (a frame planned with opts.bands): checked against
 * the frame (id, range, width, channels, image size, each row's run inside
 * the strip's band) before anything is written; its pixels written in
 * place, its border rows kept, and every seam whose two rows are now in
 * warped.  Returns as sw_cengine_strip. */
int sw_cengine_band(sw_cengine *ce, int id, uint32_t frame_id, const sw_msg_band *m,
                    sw_diag *diag);
/* A STRIP of the previous frame that completed without it (re-issued to
 * others): nothing to merge, but its render time is worker id's rate on
 * that work.  Returns 1 when it matched such a strip, 0 otherwise. */
int sw_cengine_late_strip(sw_cengine *ce, int id, uint32_t frame_id, uint32_t v0, uint32_t v1,
                          double render_ms);
/* Worker id's link: bytes per ms it takes (INFINITY on loopback), 0 while
 * unknown.  Rows the engine has not deflated yet go to it stored when the
 * link is faster than deflating them (with this machine's threads, at the
 * ratio measured so far) and then sending the smaller bytes; rows deflated
 * already go deflated.  Unknown: stored (the shared scans' rows deflate
 * only 1.03-1.5x, so only a slow link gains from deflating, and its first
 * large write measures it). */
void sw_cengine_set_link(sw_cengine *ce, int id, double bytes_per_ms);
/* A STRIP or BAND of raw bytes (its floats) came from worker id as wire bytes, the
 * coordinator took ms to decode and merge it, and the worker render_ms to
 * render it.  From these and its link the engine chooses whether worker
 * id's FRAMEs ask for raw strips (SW_FRAME_RAW, cengine_link.c): on
 * loopback always; on a measured link unless it is slower than both the
 * worker's render and the deflated path (a deflate at least as slow as the
 * inflate measured here, then the smaller bytes); with nothing measured
 * yet not, and the worker keeps its own level. */
void sw_cengine_strip_wire(sw_cengine *ce, int id, double raw, double wire, double ms,
                           double render_ms);
/* The same, saying whether its body was a zlib stream (sw_cengine_strip_wire
 * takes one as deflated when its wire bytes are fewer than its raw ones),
 * and the bytes it takes or would take run-coded (sw_msg_strip.runs_bytes;
 * sw_cengine_strip_wire: raw).  The run-coded body (protocol 7) is what
 * FRAMEs with SW_FRAME_RAW get, priced at those bytes per raw byte: a
 * bonsai strip crosses the link in 0.3 of its raw bytes. */
void sw_cengine_strip_body(sw_cengine *ce, int id, double raw, double wire, double ms,
                           double render_ms, int zlib, double runs);
int sw_cengine_strips_stored(sw_cengine *ce, int id);
/* What the last sw_cengine_strips_stored said for worker id, not decided
 * again (for reports). */
int sw_cengine_strips_asked_raw(const sw_cengine *ce, int id);
/* A STRIP of wire bytes from worker id took span_ms from the read of its
 * first bytes to the read of its last: the link back, the one its strips
 * take (strips of SW_CENGINE_ARRIVAL_MIN bytes or more count).  The engine
 * takes the median rate of the last five, and prices the link by the faster
 * of it and the link our writes measure (sw_cengine_set_link): a write's
 * time depends on the worker reading while it renders, and on the lab the
 * rows' writes measured 17-590 MB/s on a 125 MB/s link, which flipped
 * strips to deflated at 1 Gbit/s (README, issue 12).  A strip read in a
 * burst after a warp looks faster than the link, one whose window closed
 * while we warped slower: the median keeps either out. */
#define SW_CENGINE_ARRIVAL_MIN ((double)(256 << 10))
void sw_cengine_strip_arrival(sw_cengine *ce, int id, double wire, double span_ms);
/* Worker id's link as the engine prices it, bytes per ms: the faster of
 * the one sw_cengine_set_link gave and the strips' arrival measured
 * (INFINITY on loopback, 0 while neither is known).  The rows' way out and
 * the strips' way back are taken as one link (a full-duplex Ethernet; the
 * lab shapes both ways alike).  The strips' level, the rows' (stored or
 * deflated), the dead band and the coordinator's budget for rows ahead of
 * need are priced by it: with the writes' reading alone (low while the
 * worker renders instead of reading) the lab's rows went deflated in the
 * coordinator's planning and ahead of need at a quarter of the link. */
double sw_cengine_link(const sw_cengine *ce, int id);
/* The dead band on the weighted shares: a frame's split keeps the speeds
 * its shares were last planned with while moving them to the current
 * speeds would gain less frame time than the link time of the rows the
 * move sends (the workers lack them: sw_rowplan_lacking); on loopback and
 * before a link is measured the shares follow the speeds.  The number of
 * frames so far whose split the band kept where it would have moved. */
uint64_t sw_cengine_shares_held(const sw_cengine *ce);
/* Rows ahead of need, after the frame's messages: appends to out a ROWS of
 * the other principal axes' rows (those built already) that worker id
 * lacks, at most `budget` bytes of rows (sw_encoding_row_bytes) and within
 * 3/4 of opts.row_cache beyond the frame's rows, so that no DROP_ROWS
 * follows; *bytes (if not NULL) gets the bytes appended.  Sent behind the
 * frame's FRAME, the worker reads them after rendering, and a later axis
 * switch finds its rows there. */
int sw_cengine_prefetch(sw_cengine *ce, int id, size_t budget, sw_msgbuf *out, size_t *bytes,
                        sw_diag *diag);
/* Raw bytes of encoding rows deflated so far (each row once while cached). */
uint64_t sw_cengine_rows_deflated(const sw_cengine *ce);
/* Warps the merged intermediate image into *out. */
int sw_cengine_finish(sw_cengine *ce, sw_image **out, sw_diag *diag);

/* Pipelined frames.  Up to `depth` frames may be in flight at once
 * (sw_cengine_begin adds one, sw_cengine_finish takes the oldest off):
 * sw_cengine_messages gives a worker its work of every frame in flight,
 * oldest first (a worker renders its FRAMEs in order), strips are merged
 * into their own frame, and a lost worker's strips are planned again in
 * every frame in flight.  Frames finish in the order they began.  With
 * depth 1 (the default) a begin replaces a frame not finished.  m1 stays
 * at depth 1: its binary swap holds every worker within one frame.
 * Returns the depth in effect. */
#define SW_CENGINE_MAX_DEPTH 8
int sw_cengine_set_depth(sw_cengine *ce, int depth);
int sw_cengine_in_flight(const sw_cengine *ce);
/* Whether frame_id is in flight. */
int sw_cengine_is_in_flight(const sw_cengine *ce, uint32_t frame_id);
/* The oldest frame in flight: 1 when complete (sw_cengine_finish may go),
 * 0 when strips are still out, -1 when its scanlines were lost with the
 * last worker (the caller renders it itself, then sw_cengine_skip). */
int sw_cengine_ready(const sw_cengine *ce);
/* Takes the oldest frame in flight off unfinished. */
void sw_cengine_skip(sw_cengine *ce);
/* Gives up every frame in flight (a failed frame). */
void sw_cengine_abandon(sw_cengine *ce);
/* The frame the report calls below describe: the one the last begin,
 * strip or finish was about, or this call's (in flight or just finished;
 * -1 when it is neither). */
int sw_cengine_select(sw_cengine *ce, uint32_t frame_id);
/* Strips of the selected frame worker id was sent and did not answer. */
int sw_cengine_owed(const sw_cengine *ce, int id);
/* The selected frame's id, and the ms spent warping it as its strips came. */
uint32_t sw_cengine_frame_id(const sw_cengine *ce);
double sw_cengine_warp_ms(const sw_cengine *ce);
/* The same over every frame so far (a clock to take differences of). */
double sw_cengine_warp_total_ms(const sw_cengine *ce);

/* The current frame's strips, for reports: how many, and each one's range,
 * owner and render time (ms, 0 until it arrived). */
int sw_cengine_strip_count(const sw_cengine *ce);
void sw_cengine_strip_info(const sw_cengine *ce, int i, int *v0, int *v1, int *owner,
                           double *ms, uint64_t *samples);
/* Cost (samples, from the RLE) of the current frame's strip i: its scanlines', or for m1
 * the samples of its layers, for m2 of its cell rows (what the partition divided). */
double sw_cengine_strip_cost(const sw_cengine *ce, int i);
/* What the strips of an axis (0..2) cost (sw_cost.h): samples alone on
 * an axis until its fit lands (cengine_cost.c), and for every method but
 * weighted. */
const sw_cost_model *sw_cengine_cost_model(const sw_cengine *ce, int axis);
/* Waits for the cost fit running in its thread, if any (1; 0: none was):
 * its result is the axis's cost from the next frame on.  For tests and
 * measurements that must plan on the fitted cost; frames never wait. */
int sw_cengine_cost_settle(sw_cengine *ce);
/* Scanlines merged from the current frame's strip i (0 for a copy that
 * came after others had delivered its scanlines). */
int sw_cengine_strip_merged(const sw_cengine *ce, int i);

/* What the speed model did for worker id in the selected frame, for
 * reports (bench --json's per-frame records; README, "Speeds"). */
typedef struct sw_cengine_speed_rec {
  double planned;   /* the cost of its strips as planned (before any re-issue or loss) */
  double speed;     /* the speed it was planned with (samples per ms, for the frame's axis) */
  /* The timings folded into its speed when the frame finished: the cost of
   * its strips that came since the previous frame finished (of any frame in
   * flight), in general units (each axis's cost over its kind factor, so
   * that sums over frames of several axes are of one unit), and the ms
   * they took it (0, 0: none). */
  double cost, ms;
  double general;   /* its general speed after that (all kinds of work) */
  double quota;     /* the cores its CPU quota allowed at its last strip (0: no report) */
} sw_cengine_speed_rec;
/* Worker id's record; 0, or SW_EINVAL for an id out of range (*out zeroed). */
int sw_cengine_speed_record(const sw_cengine *ce, int id, sw_cengine_speed_rec *out);
/* The selected frame's planned cost, every worker's. */
double sw_cengine_planned(const sw_cengine *ce);

#endif
