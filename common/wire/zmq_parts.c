/* zmq_parts.c: bounded receipt of ZeroMQ multipart messages, and the programs' signals
 * (see zmq_parts.h). */
#include "zmq_parts.h"

#include <czmq.h>
#include <signal.h>
#include <string.h>

int prt_zmq_recv_parts(void *sock, zmq_msg_t *parts, int max, bool *too_many)
{
    int n = 0;
    *too_many = false;
    for (;;) {
        zmq_msg_t m;
        zmq_msg_init(&m);
        if (zmq_msg_recv(&m, sock, ZMQ_DONTWAIT) < 0) {
            zmq_msg_close(&m);
            return n ? n : -1;
        }
        bool more = zmq_msg_more(&m);
        if (n < max) {
            parts[n++] = m;
        } else {
            *too_many = true;
            zmq_msg_close(&m);
        }
        if (!more) return n;
    }
}

void prt_zmq_close_parts(zmq_msg_t *parts, int n)
{
    for (int i = 0; i < n; i++) zmq_msg_close(&parts[i]);
}

void prt_zmq_catch_signals(void (*handler)(int))
{
    zsys_handler_set(NULL);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = handler;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
}
