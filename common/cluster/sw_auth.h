/* sw_auth.h: the cluster's shared-secret mutual challenge-response (libsodium).
 *
 * Every connection has a connector and an acceptor, and both prove that they
 * hold the secret.  The connector's first message carries a fresh nonce, the
 * acceptor's answer carries its own, and then each side sends a proof:
 *
 *   proof = HMAC-SHA256(secret, "shearwarp-auth-v2" || ROLE || 0 ||
 *                       connector nonce || acceptor nonce)
 *
 * ROLE is the prover's role, fixed by the protocol: "worker" (connecting to
 * the coordinator), "coordinator", "peer-connector", "peer-acceptor".  So:
 * - a proof is bound to its own role, and no side verifies a proof of the
 *   role it plays itself, so nothing one side says can be reflected back to
 *   it or replayed as another role's;
 * - it is bound to both nonces, one chosen fresh by the verifier, so a
 *   recorded proof is worthless;
 * - names (worker names, ids) never enter it: no party can make another
 *   compute a proof over a string of its choosing;
 * - the acceptor sends its proof only after the connector's has verified,
 *   so an acceptor proves nothing to a party that has not proved itself.
 * Two equal nonces are refused (a connection looped back on itself).
 * The secret is the bytes of one line as given (sw_auth_make_secret makes 64
 * hex characters); it reaches a worker on its standard input, never on a
 * command line.
 */
#ifndef SW_AUTH_H
#define SW_AUTH_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sw_error.h"

#define SW_AUTH_NONCE_SIZE 32
#define SW_AUTH_MAC_SIZE 32
#define SW_AUTH_SECRET_HEX 64          /* characters of a made secret */
#define SW_AUTH_SECRET_MAX 1024        /* longest secret line accepted */
#define SW_AUTH_LABEL "shearwarp-auth-v2"

/* Initialises libsodium (once; every function below calls it too). */
int sw_auth_init(sw_diag *diag);
/* 32 random bytes. */
int sw_auth_nonce(uint8_t out[SW_AUTH_NONCE_SIZE]);
/* The prover's role (see above). */
typedef enum {
  SW_AUTH_WORKER = 1,          /* a worker, to the coordinator it connected to */
  SW_AUTH_COORDINATOR,         /* the coordinator, to a worker (after its proof) */
  SW_AUTH_PEER_CONNECTOR,      /* a worker, to the peer it connected to */
  SW_AUTH_PEER_ACCEPTOR        /* a worker, to a peer that connected (after its proof) */
} sw_auth_role;

/* The proof of role over the two nonces.  SW_EINVAL for a bad role, an empty
 * secret or two equal nonces. */
int sw_auth_proof(uint8_t out[SW_AUTH_MAC_SIZE], const void *secret, size_t secret_len,
                  sw_auth_role role, const uint8_t connector_nonce[SW_AUTH_NONCE_SIZE],
                  const uint8_t acceptor_nonce[SW_AUTH_NONCE_SIZE]);
/* 0 if mac is that proof, SW_EAUTH otherwise (constant time; two equal
 * nonces are SW_EAUTH too). */
int sw_auth_check(const uint8_t mac[SW_AUTH_MAC_SIZE], const void *secret, size_t secret_len,
                  sw_auth_role role, const uint8_t connector_nonce[SW_AUTH_NONCE_SIZE],
                  const uint8_t acceptor_nonce[SW_AUTH_NONCE_SIZE]);
/* A fresh secret: 32 random bytes as 64 lower-case hex characters and a NUL. */
int sw_auth_make_secret(char out[SW_AUTH_SECRET_HEX + 1]);
/* Reads one line from f (a worker's stdin) into buf (cap bytes with the
 * NUL), trimmed of surrounding blanks and the line end.  Returns the length,
 * or SW_EIO (read error, end of input before any line), SW_ETOOBIG (longer
 * than cap - 1), SW_EPARSE (empty after trimming, or a NUL or control byte). */
int sw_auth_read_secret(FILE *f, char *buf, size_t cap, sw_diag *diag);

#endif
