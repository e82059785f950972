/* sw_auth.h: the cluster's shared-secret challenge-response (libsodium).
 *
 * The coordinator sends a fresh random nonce (CHALLENGE); the worker answers
 * with HMAC-SHA256(secret, nonce || "shearwarp-auth-v1" || worker name)
 * (AUTH), which the coordinator recomputes and compares in constant time.
 * The label ties the answer to this protocol, the name to this worker; the
 * nonce, never reused, makes a recorded answer worthless.  The secret is the
 * bytes of one line as given (sw_auth_make_secret makes 64 hex characters);
 * it reaches a worker on its standard input, never on a command line.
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
#define SW_AUTH_LABEL "shearwarp-auth-v1"

/* Initialises libsodium (once; every function below calls it too). */
int sw_auth_init(sw_diag *diag);
/* 32 random bytes. */
int sw_auth_nonce(uint8_t out[SW_AUTH_NONCE_SIZE]);
/* HMAC-SHA256(secret, nonce || label || name); name is NUL-terminated. */
int sw_auth_response(uint8_t out[SW_AUTH_MAC_SIZE], const void *secret, size_t secret_len,
                     const uint8_t nonce[SW_AUTH_NONCE_SIZE], const char *name);
/* 0 if mac is the right response, SW_EAUTH otherwise (constant time). */
int sw_auth_verify(const uint8_t mac[SW_AUTH_MAC_SIZE], const void *secret,
                   size_t secret_len, const uint8_t nonce[SW_AUTH_NONCE_SIZE],
                   const char *name);
/* Peer (worker-to-worker) handshake answers: HMAC-SHA256 as above over the
 * other end's nonce with the name "peer-accept:ID" (acceptor) or
 * "peer-connect:ID" (connector), ID the answering worker's id in decimal.
 * The role in the name keeps one end's answer from being replayed as the
 * other's (a reflection). */
int sw_auth_peer_response(uint8_t out[SW_AUTH_MAC_SIZE], const void *secret,
                          size_t secret_len, const uint8_t nonce[SW_AUTH_NONCE_SIZE],
                          int acceptor, uint32_t id);
int sw_auth_peer_verify(const uint8_t mac[SW_AUTH_MAC_SIZE], const void *secret,
                        size_t secret_len, const uint8_t nonce[SW_AUTH_NONCE_SIZE],
                        int acceptor, uint32_t id);
/* A fresh secret: 32 random bytes as 64 lower-case hex characters and a NUL. */
int sw_auth_make_secret(char out[SW_AUTH_SECRET_HEX + 1]);
/* Reads one line from f (a worker's stdin) into buf (cap bytes with the
 * NUL), trimmed of surrounding blanks and the line end.  Returns the length,
 * or SW_EIO (read error, end of input before any line), SW_ETOOBIG (longer
 * than cap - 1), SW_EPARSE (empty after trimming, or a NUL or control byte). */
int sw_auth_read_secret(FILE *f, char *buf, size_t cap, sw_diag *diag);

#endif
