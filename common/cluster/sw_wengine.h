/* sw_wengine.h: a cluster worker's job, independent of any transport.
 *
 * The engine keeps what the coordinator sent: the scene (volume shape,
 * classifier, settings) and, per principal axis, the encoding rows it was
 * given (sw_rowstore.h), which stay until the coordinator drops them
 * (DROP_ROWS), so an orbit resends only what a new view adds.  A FRAME renders the strips it names with this
 * process's threads and answers one STRIP per strip.  bin/worker feeds it
 * from a socket; the tests feed it directly.
 */
#ifndef SW_WENGINE_H
#define SW_WENGINE_H

#include <stddef.h>

#include "sw_error.h"
#include "sw_proto.h"
#include "sw_shmring.h"

typedef struct sw_wengine sw_wengine;

/* threads <= 0: all cores.  slow >= 1 stretches every render by that factor
 * (heterogeneous clusters in tests and benchmarks only). */
int sw_wengine_create(sw_wengine **out, int threads, double slow, sw_diag *diag);
void sw_wengine_free(sw_wengine *w);   /* accepts NULL */

/* Handles one decoded, authenticated message from the coordinator (SCENE,
 * ROWS, DROP_ROWS, FRAME, CALIBRATE, HEARTBEAT, PEERS; others are ignored) and
 * appends the replies to out.  A ROWS message's body is taken over (set to
 * NULL in m).  Errors are the coordinator's to hear: the caller sends an
 * ERROR with the diagnostic. */
int sw_wengine_handle(sw_wengine *w, sw_msg *m, sw_msgbuf *out, sw_diag *diag);

/* m1's binary swap.  A SW_FRAME_SWAP FRAME renders the worker's partial
 * image, then composites it with the other ranks' over rounds of peer
 * messages (STRIPs of half-regions, sw_bswap_step_at); the last round
 * answers the coordinator (in out) with the region this worker owns.  The
 * worker's own id comes in PEERS (handled above).
 *
 * sw_wengine_handle_peer takes a decoded, authenticated message from peer
 * `from` (only STRIP matters; its data is taken over): a half for a round
 * of the current frame is composited when its round comes, one for a later
 * frame waits for that FRAME, one for an earlier frame is dropped; a half
 * that is not that peer's to send (wrong range, round, frame shape) is an
 * error (the caller closes that peer's connection).
 * sw_wengine_peer_take moves the next message for a peer into out, which
 * must be empty, and its destination id into *dest: 1, or 0 when none is
 * queued.  Call it until 0 after every handle and handle_peer. */
int sw_wengine_handle_peer(sw_wengine *w, uint32_t from, sw_msg *m, sw_msgbuf *out,
                           sw_diag *diag);
int sw_wengine_peer_take(sw_wengine *w, uint32_t *dest, sw_msgbuf *out);

/* The zlib level (0..9) of the strips it answers, 1 by default.  0 (stored
 * blocks: still a zlib stream, checked by its Adler-32) suits a loopback
 * link, where compressing costs more time than the bytes it saves.  Also
 * SW_PROTO_LEVEL_RAW (raw bodies) or SW_PROTO_LEVEL_RUNS (run-coded, the
 * transparent pixels left out: what a FRAME with SW_FRAME_RAW gets). */
void sw_wengine_set_strip_level(sw_wengine *w, int level);
/* on: that level is only a default, and a FRAME with SW_FRAME_RAW (the
 * coordinator's choice by its link, sw_cengine_strips_stored) is answered
 * with run-coded bodies (SW_PROTO_LEVEL_RUNS: no zlib stream, the
 * transparent pixels left out), one with SW_FRAME_STORED stored; off
 * (the default): the level above, whatever the FRAME says. */
void sw_wengine_set_strip_auto(sw_wengine *w, int on);

/* The coordinator's shared ring (sw_shmring.h; borrowed, outliving the
 * engine, NULL: none): the bodies of the STRIPs and BANDs it answers go
 * there while it has room, over TCP otherwise.  Never for m1's halves
 * between workers.  sw_wengine_shm_sent counts the answers that went so. */
void sw_wengine_set_ring(sw_wengine *w, sw_shmring *ring);
uint64_t sw_wengine_shm_sent(const sw_wengine *w);

/* Bytes of encoding rows held, all axes (sw_rowstore.h): what the
 * coordinator's DROP_ROWS bound (sw_cengine_opts.row_cache) keeps in check. */
size_t sw_wengine_bytes_held(const sw_wengine *w);

#endif
