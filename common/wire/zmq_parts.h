/* zmq_parts.h: receiving whole ZeroMQ multipart messages, bounded, and catching signals
 * past CZMQ, for the coordinator and the worker (the only two users of ZeroMQ). */
#ifndef PRT_ZMQ_PARTS_H
#define PRT_ZMQ_PARTS_H

#include <stdbool.h>
#include <zmq.h>

/* Receives one multipart message from sock without blocking, keeping at most max parts in
 * parts[] (initialised zmq_msg_t the caller closes with prt_zmq_close_parts); the rest are
 * read and dropped, with *too_many set. Returns the number of parts kept, or -1 when no
 * message was waiting. This function can't fail otherwise. */
int prt_zmq_recv_parts(void *sock, zmq_msg_t *parts, int max, bool *too_many);

/* Closes parts[0 .. n-1]. This function can't fail. */
void prt_zmq_close_parts(zmq_msg_t *parts, int n);

/* Turns CZMQ's own SIGINT/SIGTERM handler off and installs handler for both (no SA_RESTART:
 * a blocking poll returns). This function can't fail. */
void prt_zmq_catch_signals(void (*handler)(int));

#endif
