/* fuzz_proto.c: the stream decoder and every message decoder, fed bytes as
 * a hostile peer would send them (in chunks the first byte chooses), with
 * and without the connection state machine (coordinator, worker and peer
 * roles). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sw_proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  if (n < 1)
    return 0;
  /* The first byte: chunk size, role, and whether the state machine runs.
   * Bit 0x20 picks a peer connection (0x80 then: the accepting end). */
  size_t chunk = (size_t)(data[0] % 17) + 1;
  int role = data[0] & 0x80 ? SW_ROLE_WORKER : SW_ROLE_COORDINATOR;
  if (data[0] & 0x20)
    role = data[0] & 0x80 ? SW_ROLE_PEER_ACCEPT : SW_ROLE_PEER_CONNECT;
  int stateful = data[0] & 0x40;
  data++;
  n--;
  sw_proto_conn conn;
  sw_proto_conn_init(&conn, role);
  sw_proto_stream s;
  sw_proto_stream_init(&s, (size_t)1 << 24, stateful ? &conn : NULL);
  size_t off = 0;
  sw_diag d;
  while (off < n) {
    size_t len = n - off < chunk ? n - off : chunk, used = 0;
    int r = sw_proto_stream_feed(&s, data + off, len, &used, &d);
    if (r < 0)
      break;
    off += used;
    if (r == 1) {
      sw_msg m;
      memset(&m, 0, sizeof m);
      if (sw_proto_decode(&m, &s.hdr, s.buf, &d) == 0)
        sw_proto_msg_free(&m);
    } else if (used == 0) {
      break;
    }
  }
  sw_proto_stream_destroy(&s);
  return 0;
}
