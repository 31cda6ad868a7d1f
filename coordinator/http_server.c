/* http_server.c: the route table behind libmicrohttpd (see http_server.h). */
#include "http_server.h"

#include <arpa/inet.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <sodium.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct http_server {
    struct MHD_Daemon *daemon;           /* the library's server, its own thread */
    http_route_t routes[HTTP_MAX_ROUTES]; /* what is served */
    size_t count;                        /* how many routes */
    char token[HTTP_TOKEN_CHARS + 1];    /* required ?token=, or "" for none */
    int port;                            /* the bound port */
    atomic_uint_fast64_t served;         /* 200 answers so far */
};

/* Headers every answer carries: the page may load nothing from anywhere but this server,
 * and the token in its address is not passed on. */
static void add_common_headers(struct MHD_Response *r, const char *type)
{
    MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, type);
    MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store");
    MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(r, "Referrer-Policy", "no-referrer");
    MHD_add_response_header(r, "Content-Security-Policy",
                            "default-src 'self'; img-src 'self' data:; style-src 'self'; "
                            "connect-src 'self'; frame-ancestors 'none'");
}

/* Queues a short plain-text answer with the given status. */
static enum MHD_Result answer_text(struct MHD_Connection *c, unsigned status, const char *text)
{
    struct MHD_Response *r =
        MHD_create_response_from_buffer(strlen(text), (void *)text, MHD_RESPMEM_PERSISTENT);
    if (!r) return MHD_NO;
    add_common_headers(r, "text/plain; charset=utf-8");
    if (status == MHD_HTTP_METHOD_NOT_ALLOWED) MHD_add_response_header(r, MHD_HTTP_HEADER_ALLOW, "GET, HEAD");
    enum MHD_Result q = MHD_queue_response(c, status, r);
    MHD_destroy_response(r);
    return q;
}

/* True when the request carries the server's token (or none is required), compared in
 * constant time. */
static bool token_ok(const http_server_t *self, struct MHD_Connection *c)
{
    if (!self->token[0]) return true;
    const char *t = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "token");
    return t && strlen(t) == HTTP_TOKEN_CHARS &&
           sodium_memcmp(t, self->token, HTTP_TOKEN_CHARS) == 0;
}

/* The request's path and arguments as sent: nothing is percent-decoded, so a route matches
 * only its own bytes ("%2e%2e", "%00" and "%2f" are not routes) and a token is its hex. */
static size_t keep_escapes(void *cls, struct MHD_Connection *c, char *s)
{
    (void)cls, (void)c;
    return strlen(s);
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *c, const char *url,
                                  const char *method, const char *version,
                                  const char *upload_data, size_t *upload_data_size,
                                  void **con_cls)
{
    (void)version, (void)upload_data, (void)upload_data_size, (void)con_cls;
    http_server_t *self = cls;
    if (strcmp(method, MHD_HTTP_METHOD_GET) && strcmp(method, MHD_HTTP_METHOD_HEAD))
        return answer_text(c, MHD_HTTP_METHOD_NOT_ALLOWED, "method not allowed\n");
    if (!token_ok(self, c)) return answer_text(c, MHD_HTTP_FORBIDDEN, "forbidden\n");
    const http_route_t *route = NULL;
    for (size_t i = 0; i < self->count && !route; i++)
        if (!strcmp(url, self->routes[i].path)) route = &self->routes[i];
    if (!route) return answer_text(c, MHD_HTTP_NOT_FOUND, "not found\n");
    struct MHD_Response *r = MHD_create_response_from_buffer(route->size, (void *)route->body,
                                                             MHD_RESPMEM_PERSISTENT);
    if (!r) return MHD_NO;
    add_common_headers(r, route->content_type);
    enum MHD_Result q = MHD_queue_response(c, MHD_HTTP_OK, r);
    MHD_destroy_response(r);
    if (q == MHD_YES) atomic_fetch_add(&self->served, 1);
    return q;
}

prt_rc_t http_parse_bind(const char *text, char host[16], int *port, bool *loopback,
                         prt_err_t *err)
{
    const char *colon = strrchr(text, ':');
    size_t n = colon ? (size_t)(colon - text) : 0;
    char name[64], *end = NULL;
    if (!colon || n == 0 || n >= sizeof name)
        return prt_err_set(err, PRT_ERR_ARG, "--bind: '%s' is not HOST:PORT", text);
    memcpy(name, text, n);
    name[n] = '\0';
    long p = strtol(colon + 1, &end, 10);
    if (!colon[1] || *end || p < 0 || p > 65535)
        return prt_err_set(err, PRT_ERR_ARG, "--bind: '%s': the port is not 0 .. 65535", text);
    struct in_addr a;
    if (!strcmp(name, "localhost")) snprintf(name, sizeof name, "127.0.0.1");
    if (inet_pton(AF_INET, name, &a) != 1)
        return prt_err_set(err, PRT_ERR_ARG, "--bind: '%s': the host is not an IPv4 address "
                           "or localhost", text);
    inet_ntop(AF_INET, &a, host, 16);
    *port = (int)p;
    *loopback = (ntohl(a.s_addr) >> 24) == 127;
    return PRT_OK;
}

prt_rc_t http_random_token(char token[HTTP_TOKEN_CHARS + 1], prt_err_t *err)
{
    unsigned char bytes[HTTP_TOKEN_CHARS / 2];
    if (sodium_init() < 0) return prt_err_set(err, PRT_ERR_INTERNAL, "libsodium cannot start");
    randombytes_buf(bytes, sizeof bytes);
    sodium_bin2hex(token, HTTP_TOKEN_CHARS + 1, bytes, sizeof bytes);
    sodium_memzero(bytes, sizeof bytes);
    return PRT_OK;
}

http_server_t *http_server_new(const char *host, int port, const http_route_t *routes,
                               size_t count, const char *token, prt_err_t *err)
{
    struct sockaddr_in addr;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)port);
    if (count > HTTP_MAX_ROUTES || (token && strlen(token) != HTTP_TOKEN_CHARS) ||
        inet_pton(AF_INET, host, &addr.sin_addr) != 1) {
        prt_err_set(err, PRT_ERR_ARG, "http: bad host '%s', token or %zu routes", host, count);
        return NULL;
    }
    http_server_t *self = calloc(1, sizeof *self);
    if (!self) {
        prt_err_set(err, PRT_ERR_NOMEM, "http: out of memory");
        return NULL;
    }
    memcpy(self->routes, routes, count * sizeof *routes);
    self->count = count;
    if (token) memcpy(self->token, token, HTTP_TOKEN_CHARS + 1);
    self->daemon = MHD_start_daemon(
        MHD_USE_AUTO_INTERNAL_THREAD, (uint16_t)port, NULL, NULL, on_request, self,
        MHD_OPTION_SOCK_ADDR, (struct sockaddr *)&addr,
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)HTTP_HEADER_LIMIT_BYTES,
        MHD_OPTION_CONNECTION_LIMIT, (unsigned)HTTP_MAX_CONNECTIONS,
        MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)HTTP_MAX_CONNECTIONS,
        MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)HTTP_TIMEOUT_S,
        MHD_OPTION_UNESCAPE_CALLBACK, keep_escapes, NULL, MHD_OPTION_END);
    const union MHD_DaemonInfo *info =
        self->daemon ? MHD_get_daemon_info(self->daemon, MHD_DAEMON_INFO_BIND_PORT) : NULL;
    if (!info) {
        prt_err_set(err, PRT_ERR_IO, "http: cannot listen on %s:%d (in use, or not an address "
                    "of this machine)", host, port);
        http_server_destroy(&self);
        return NULL;
    }
    self->port = info->port;
    return self;
}

int http_server_port(const http_server_t *self) { return self->port; }

uint64_t http_server_served(const http_server_t *self)
{
    return atomic_load(&((http_server_t *)self)->served);
}

void http_server_destroy(http_server_t **self_p)
{
    if (!self_p || !*self_p) return;
    if ((*self_p)->daemon) MHD_stop_daemon((*self_p)->daemon);
    free(*self_p);
    *self_p = NULL;
}
