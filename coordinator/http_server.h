/* http_server.h: the embedded HTTP server of `view` (libmicrohttpd, docs/viewer.md): a fixed
 * table of routes, each an exact path and a body held in memory, answered to GET and HEAD on
 * a thread of its own. Nothing else is served: no file system, no directory, no path
 * traversal; paths are matched as sent, never percent-decoded; an unknown path is 404, another method 405, a wrong or missing token 403, a
 * request whose headers pass the memory limit is refused by the library (431) and closed. */
#ifndef PRT_HTTP_SERVER_H
#define PRT_HTTP_SERVER_H

#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define HTTP_MAX_ROUTES 64          /* most routes a server serves */
#define HTTP_HEADER_LIMIT_BYTES 16384 /* memory of a connection: request line and headers */
#define HTTP_MAX_CONNECTIONS 32     /* open connections at once (and from one address) */
#define HTTP_TIMEOUT_S 30           /* an idle connection is closed after this */
#define HTTP_TOKEN_CHARS 32         /* hex characters of an access token */

/* One thing served: an exact path and its body. */
typedef struct http_route {
    const char *path;         /* "/" or "/data/mesh.bin": matched byte for byte */
    const char *content_type; /* its Content-Type */
    const void *body;         /* its bytes, the caller's, alive while the server runs */
    size_t size;              /* how many */
} http_route_t;

typedef struct http_server http_server_t;

/* Parses "HOST:PORT" (HOST an IPv4 address or "localhost", PORT 0 .. 65535, 0: any free
 * port) into host (dotted quad, 16 bytes), *port and *loopback (HOST in 127.0.0.0/8).
 * PRT_OK or PRT_ERR_ARG naming the text. */
prt_rc_t http_parse_bind(const char *text, char host[16], int *port, bool *loopback,
                         prt_err_t *err);

/* Fills token with HTTP_TOKEN_CHARS random hex characters and a NUL (libsodium's
 * randombytes). PRT_OK, or PRT_ERR_INTERNAL when libsodium cannot start. */
prt_rc_t http_random_token(char token[HTTP_TOKEN_CHARS + 1], prt_err_t *err);

/* Serves the count routes (the table is copied, the bodies are not) on host:port (as
 * http_parse_bind gives them). With token not NULL every request must carry ?token=TOKEN.
 * Returns the running server, or NULL with err set: PRT_ERR_ARG (a bad host, too many
 * routes), PRT_ERR_IO (the address cannot be bound: the message names it). */
http_server_t *http_server_new(const char *host, int port, const http_route_t *routes,
                               size_t count, const char *token, prt_err_t *err);

/* The port the server listens on (the one chosen for port 0). This function can't fail. */
int http_server_port(const http_server_t *self);

/* How many requests got a route's body (status 200) so far. This function can't fail. */
uint64_t http_server_served(const http_server_t *self);

/* Stops serving (open connections are closed), destroys *self_p and sets it to NULL; safe on
 * NULL and twice. */
void http_server_destroy(http_server_t **self_p);

#endif
