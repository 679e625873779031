/* watch.h - the terminal tools on a running controller's command socket:
 *   accumctl record [--seconds S] [--socket PATH] FILE   the flight recorder's rows to FILE
 *   accumctl watch [--socket PATH] [--interval S]        the live values, refreshed in place
 * Each returns the exit status: 0, 1 a failure (the server's error, a lost socket, an output
 * not written), 2 bad usage or no server. */
#ifndef WATCH_H
#define WATCH_H

#include <stddef.h>

int watch_cmd_record(int argc, char **argv);
int watch_cmd_watch(int argc, char **argv);

/* Each wait of theirs on the socket, the connection's and each read's: longer, and the controller
 * is lost. */
#define WATCH_IO_TIMEOUT_S 5.0

/* The command socket's client (sockclient.h) for these and the tools beside them (accumctl
 * trend): one command; each line of the reply but the last to SINK (if not NULL), the last,
 * "ok ..." or "error: ...", into LAST. Returns 0 for ok, 1 for the server's error (in ERR) or
 * SINK's failure, 2 when the socket is not there or was lost (ERR says why). */
int watch_request(const char *path, const char *cmd, int (*sink)(void *, const char *), void *user,
                  char *last, size_t lastlen, char *err, size_t errlen);
/* What an "ok ..." line says after its ok. */
const char *watch_ok_text(const char *last);
/* sock.path's default. */
const char *watch_default_socket(void);

#endif
