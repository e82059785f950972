/* wire.c: the message types and who sends them, their payload bounds, and
 * the 16-byte header (sw_wire.h). */
#include "sw_wire.h"

#include "sw_le.h"

/* ---- Type table ------------------------------------------------------------ */

/* Who sends a type, on each kind of connection: W and C on a coordinator-
 * worker connection, PC (the connecting worker) and PA (the accepting one)
 * on a peer connection.  A type without a bit of a kind is refused on that
 * kind of connection. */
#define CW_DIRS (SW_PROTO_FROM_WORKER | SW_PROTO_FROM_COORDINATOR)
#define PEER_DIRS (SW_PROTO_FROM_CONNECTOR | SW_PROTO_FROM_ACCEPTOR)
#define W SW_PROTO_FROM_WORKER
#define C SW_PROTO_FROM_COORDINATOR
#define PC SW_PROTO_FROM_CONNECTOR
#define PA SW_PROTO_FROM_ACCEPTOR
#define MIB (1024u * 1024u)

/* Fixed parts of the variable-length payloads. */
#define HELLO_FIXED 47u    /* u16 version, u8 len, u16 cores, u16 threads, f64 slow, nonce */
#define SCENE_FIXED 86u
#define ROWS_FIXED 24u
#define DROP_FIXED 8u
#define FRAME_FIXED 48u
#define STRIP_FIXED 48u
#define BAND_FIXED 72u     /* STRIP's 48, f64 warp_ms, u32 image w, h, rows y0, y1 */
#define ERROR_FIXED 6u
#define PEERS_FIXED 8u     /* u32 self, u32 n */
#define PEERS_MAX (PEERS_FIXED + SW_PROTO_MAX_PEERS * (SW_PROTO_PEER_ENTRY + SW_PROTO_HOST_MAX))

/* The largest FRAME (a SWAP frame with every strip and rank) fits its bound. */
_Static_assert(FRAME_FIXED + 8ull * SW_PROTO_MAX_STRIPS + 4 + 4ull * SW_PROTO_MAX_PEERS <= MIB,
               "FRAME bound");

static const struct {
  const char *name;
  int dir;
  uint32_t min, max;
} sw__msg_info[SW_MSG_LAST] = {
  [SW_MSG_UNKNOWN] = { "UNKNOWN", 0, 0, 0 },
  [SW_MSG_HELLO] = { "HELLO", W, HELLO_FIXED + 1, 256 },
  [SW_MSG_CHALLENGE] = { "CHALLENGE", C, SW_PROTO_NONCE_SIZE, SW_PROTO_NONCE_SIZE },
  [SW_MSG_AUTH] = { "AUTH", W, SW_PROTO_MAC_SIZE, SW_PROTO_MAC_SIZE },
  [SW_MSG_AUTH_OK] = { "AUTH_OK", C, SW_PROTO_MAC_SIZE, SW_PROTO_MAC_SIZE },
  [SW_MSG_AUTH_FAIL] = { "AUTH_FAIL", C, 0, 0 },
  [SW_MSG_SCENE] = { "SCENE", C, SCENE_FIXED, 2 * MIB },
  [SW_MSG_ROWS] = { "ROWS", C, ROWS_FIXED, 1024 * MIB },
  [SW_MSG_DROP_ROWS] = { "DROP_ROWS", C, DROP_FIXED, 64 * MIB },
  [SW_MSG_FRAME] = { "FRAME", C, FRAME_FIXED, 1 * MIB },
  [SW_MSG_STRIP] = { "STRIP", W | PC | PA, STRIP_FIXED, 256 * MIB },
  [SW_MSG_HEARTBEAT] = { "HEARTBEAT", W | C | PC | PA, 16, 16 },
  [SW_MSG_CALIBRATE] = { "CALIBRATE", C, 36, 36 },
  [SW_MSG_CALIBRATE_RESULT] = { "CALIBRATE_RESULT", W, 16, 16 },
  [SW_MSG_ERROR] = { "ERROR", W | C | PC | PA, ERROR_FIXED, ERROR_FIXED + SW_PROTO_TEXT_MAX },
  [SW_MSG_BYE] = { "BYE", W | C | PC | PA, 0, 0 },
  [SW_MSG_PEER_PORT] = { "PEER_PORT", W, 4, 4 },
  [SW_MSG_PEERS] = { "PEERS", C, PEERS_FIXED, PEERS_MAX },
  [SW_MSG_PEER_HELLO] = { "PEER_HELLO", PC, 4 + SW_PROTO_NONCE_SIZE, 4 + SW_PROTO_NONCE_SIZE },
  [SW_MSG_PEER_AUTH] = { "PEER_AUTH", PC | PA, 4 + SW_PROTO_MAC_SIZE, 4 + SW_PROTO_MAC_SIZE },
  [SW_MSG_PEER_CHALLENGE] = { "PEER_CHALLENGE", PA, 4 + SW_PROTO_NONCE_SIZE,
                              4 + SW_PROTO_NONCE_SIZE },
  [SW_MSG_BAND] = { "BAND", W, BAND_FIXED, 256 * MIB },
};

#undef W
#undef C
#undef PC
#undef PA

int
sw_wire_type_ok(int type)
{
  return type > SW_MSG_UNKNOWN && type < SW_MSG_LAST;
}

const char *
sw_wire_type_name(int type)
{
  return sw_wire_type_ok(type) ? sw__msg_info[type].name : "UNKNOWN";
}

int
sw_wire_senders(int type)
{
  return sw_wire_type_ok(type) ? sw__msg_info[type].dir : 0;
}

uint32_t
sw_wire_max_payload(int type)
{
  return sw_wire_type_ok(type) ? sw__msg_info[type].max : 0;
}

uint32_t
sw_wire_min_payload(int type)
{
  return sw_wire_type_ok(type) ? sw__msg_info[type].min : 0;
}

/* The public bits: peer messages travel from worker to worker, so a worker
 * is their sender. */
int
sw_wire_direction(int type)
{
  if (!sw_wire_type_ok(type))
    return 0;
  int dir = sw__msg_info[type].dir;
  return (dir & CW_DIRS) | (dir & PEER_DIRS ? SW_PROTO_FROM_WORKER : 0);
}

/* ---- Header ---------------------------------------------------------------- */

int
sw_wire_parse_header(const uint8_t hdr[SW_PROTO_HEADER_SIZE], sw_msg_header *out,
                     sw_diag *diag)
{
  sw_msg_header h;
  h.magic = sw_le_ld32(hdr);
  h.version = sw_le_ld16(hdr + 4);
  h.type = sw_le_ld16(hdr + 6);
  h.length = sw_le_ld32(hdr + 8);
  h.id = sw_le_ld32(hdr + 12);
  if (h.magic != SW_PROTO_MAGIC)
    return sw_diag_set(diag, SW_EPROTO, "proto: bad magic 0x%08x (not a shearwarp peer)",
                       (unsigned)h.magic);
  if (h.version != SW_PROTO_VERSION)
    return sw_diag_set(diag, SW_EPROTO, "proto: protocol version %u, this end speaks %d",
                       (unsigned)h.version, SW_PROTO_VERSION);
  if (!sw_wire_type_ok(h.type))
    return sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h.type);
  if (h.length > sw__msg_info[h.type].max)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %s declares %lu payload bytes, at most %lu",
                       sw__msg_info[h.type].name, (unsigned long)h.length,
                       (unsigned long)sw__msg_info[h.type].max);
  if (h.length < sw__msg_info[h.type].min)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s declares %lu payload bytes, at least %lu",
                       sw__msg_info[h.type].name, (unsigned long)h.length,
                       (unsigned long)sw__msg_info[h.type].min);
  *out = h;
  return 0;
}
