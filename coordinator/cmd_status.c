/* cmd_status.c: `prt-coordinator status --connect ENDPOINT`: asks a running farm run (started
 * with --status ENDPOINT) how it is doing, and prints the answer. */
#include "cli.h"
#include "commands.h"

#include <czmq.h>
#include <stdio.h>
#include <string.h>

int cmd_status(int argc, char **argv)
{
    const char *endpoint = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: prt-coordinator status --connect ENDPOINT\n"
                   "Prints the stage, progress and workers of the bake started with --status ENDPOINT.\n");
            return 0;
        }
        if (!strcmp(argv[i], "--connect") && i + 1 < argc) {
            endpoint = argv[++i];
        } else {
            fprintf(stderr, "prt-coordinator status: unknown option '%s' (try --help)\n", argv[i]);
            return 2;
        }
    }
    if (!endpoint) {
        fprintf(stderr, "prt-coordinator status: --connect ENDPOINT is required\n");
        return 2;
    }
    prt_err_t err = {0};
    if (cli_check_endpoint("--connect", endpoint, &err)) {
        fprintf(stderr, "prt-coordinator status: %s\n", err.msg);
        return 2;
    }
    zsys_handler_set(NULL);
    int code = 1;
    zsock_t *req = zsock_new(ZMQ_REQ);
    if (!req) {
        fprintf(stderr, "prt-coordinator status: cannot create a ZeroMQ socket\n");
        return 1;
    }
    zsock_set_linger(req, 0);
    zsock_set_rcvtimeo(req, 5000);
    zsock_set_maxmsgsize(req, 16 << 20);
    if (zsock_connect(req, "%s", endpoint) != 0) {
        fprintf(stderr, "prt-coordinator status: cannot connect to '%s'\n", endpoint);
        goto done;
    }
    zstr_send(req, "status");
    char *text = zstr_recv(req);
    if (!text) {
        fprintf(stderr, "prt-coordinator status: no answer from %s in 5 s (is a bake running "
                        "with --status %s?)\n", endpoint, endpoint);
        goto done;
    }
    fputs(text, stdout);
    zstr_free(&text);
    code = 0;
done:
    zsock_destroy(&req);
    return code;
}

