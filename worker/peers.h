/* peers.h: a worker's connections to the other workers, for m1's binary
 * swap (sw_wengine.h).
 *
 * The worker listens on the address it reaches the coordinator from (so a
 * worker the coordinator can reach is reachable there too), on a port the
 * system picks; the coordinator learns the port (PEER_PORT) and hands every
 * worker the table of the others (PEERS).  Connections are made on demand,
 * the first time a half goes to a worker, and kept.  Both ends prove the
 * shared secret before any image data moves (PEER_HELLO, PEER_CHALLENGE,
 * the connector's PEER_AUTH, then the acceptor's; sw_auth.h; the proto
 * module checks the order).  Sockets are non-blocking and every write
 * is queued and flushed as the socket takes it, so two partners sending
 * their halves to each other at once never wait on each other; the owner
 * polls the descriptors sw_peers_pollfds gives and calls sw_peers_service.
 *
 * The module owns its sockets and buffers; the secret stays the caller's
 * and must outlive it.
 */
#ifndef SW_WORKER_PEERS_H
#define SW_WORKER_PEERS_H

#include <poll.h>
#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"
#include "sw_proto.h"

typedef struct sw_peers sw_peers;

typedef void (*sw_peers_log_fn)(const char *fmt, ...);

/* Listens beside coord_fd's local address.  err logs failures, info events
 * (either may be NULL).  cap bounds a peer message's payload. */
int sw_peers_create(sw_peers **out, int coord_fd, const char *secret, size_t secret_len,
                    size_t cap, sw_peers_log_fn err, sw_peers_log_fn info, sw_diag *diag);
void sw_peers_free(sw_peers *p);   /* closes everything; accepts NULL */
uint16_t sw_peers_port(const sw_peers *p);

/* The coordinator's PEERS: this worker's id and where the others listen. */
int sw_peers_set_table(sw_peers *p, const sw_msg_peers *m, sw_diag *diag);

/* Queues the complete messages in msg (emptied) for worker dest,
 * connecting when there is no connection yet.  SW_EPEER when dest is not
 * in the table or cannot be connected to. */
int sw_peers_send(sw_peers *p, uint32_t dest, sw_msgbuf *msg, sw_diag *diag);

/* Appends the descriptors to poll (at most cap); returns how many. */
int sw_peers_pollfds(const sw_peers *p, struct pollfd *fds, int cap);

/* A message from an authenticated peer (STRIP, HEARTBEAT): 0, or an error
 * that closes that peer's connection. */
typedef int (*sw_peers_msg_fn)(void *arg, uint32_t from, sw_msg *m, sw_diag *diag);

/* Accepts, reads, writes and authenticates after a poll over the
 * descriptors of sw_peers_pollfds (fds, n as it returned), also after a
 * poll that timed out (it closes handshakes older than 5 s).  Connections
 * that fail are closed and logged.  Returns 0, or SW_EPEER when a
 * connection closed with messages it never delivered (diag says which
 * worker): the frame they belong to cannot complete by swapping. */
int sw_peers_service(sw_peers *p, const struct pollfd *fds, int n, sw_peers_msg_fn on_msg,
                     void *arg, sw_diag *diag);

#endif
