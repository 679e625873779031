/* watch.h - the terminal tools on a running controller's command socket:
 *   accumctl record [--seconds S] [--socket PATH] FILE   the flight recorder's rows to FILE
 *   accumctl watch [--socket PATH] [--interval S]        the live values, refreshed in place
 *   accumctl trend [--socket PATH] [--seconds S] [--png FILE]   tension and pressure plotted
 * Each returns the exit status: 0, 1 a failure (the server's error, a lost socket, an output
 * not written), 2 bad usage or no server. */
#ifndef WATCH_H
#define WATCH_H

int watch_cmd_record(int argc, char **argv);
int watch_cmd_watch(int argc, char **argv);
int watch_cmd_trend(int argc, char **argv);

#endif
