/* sockclient.h - the command socket's one client (ctlsock.h's protocol): connects to the socket,
 * sends one command line and reads the reply line by line, each line but the last to a sink, up
 * to its last line, "ok ..." or "error: ...". Its users: accumctl status, get, set, ack, mode,
 * log and recipe (ctlsock_client), dump (params_dump_client), record, watch and trend
 * (watch_request).
 *
 * Two limits, either or both, as the command needs:
 *   deadline_s  the whole exchange's: the connection, the line and the whole answer (a command's
 *               answer, one write from the server)
 *   idle_s      each wait's: the connection, then each read (a stream of rows, megabytes long,
 *               that may take minutes but never stops for long)
 * Without either the client waits as long as the server takes. The messages start
 * "--socket PATH: " (but SINK's, "the output failed"). */
#ifndef SOCKCLIENT_H
#define SOCKCLIENT_H

#include <stddef.h>

/* How a request ended. */
enum sockclient_end {
    SOCKCLIENT_OK,        /* the last line is "ok ..." */
    SOCKCLIENT_REFUSED,   /* the last line is "error: ..." (the server's) */
    SOCKCLIENT_SINK,      /* the sink refused a line ("the output failed") */
    SOCKCLIENT_FAILED,    /* the path cannot be a socket's, or a socket call failed */
    SOCKCLIENT_NO_SERVER, /* connecting failed: nothing there, or nobody listening */
    SOCKCLIENT_BUSY,      /* the server took no connection within the limit */
    SOCKCLIENT_SLOW,      /* no whole answer within deadline_s */
    SOCKCLIENT_ENDED,     /* the reply ended before its last line (closed, failed, or quiet for
                             idle_s) */
};

struct sockclient_req {
    const char *path;          /* the socket */
    const char *line;          /* the command, without its newline */
    double deadline_s, idle_s; /* see above; 0: none */
    /* after the limits' messages, e.g. "--timeout S waits longer"; NULL: none */
    const char *hint;
    /* each line of the reply but the last, its newline dropped; nonzero stops the request. NULL:
     * the lines are dropped. */
    int (*sink)(void *user, const char *line);
    void *user;
};

struct sockclient_reply {
    enum sockclient_end end;
    const char *last; /* OK and REFUSED: the last line, without its newline */
    const char *rest; /* the others: the reply's text not handed on (a line it stopped in) */
    char err[640];    /* the others: what happened */
    /* the client's own: the reply as it is read */
    char buf[65536];
    size_t n, off;
};

/* One request. Returns 0 (OK), 1 (REFUSED, SINK) or 2 (the others); r->end says which. The
 * reply is large (its buffer): a caller's static, or the heap's. */
int sockclient_request(const struct sockclient_req *q, struct sockclient_reply *r);

#endif
