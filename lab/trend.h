/* trend.h - accumctl trend [--socket PATH] [--seconds S] [--png FILE]: the tension and the
 * pressure (with its reference) of a running controller's last S seconds, from its flight
 * recorder, plotted by gnuplot in the terminal or to a PNG. Returns the exit status: 0, 1 a
 * failure (the server's error, a lost socket, a plot not drawn), 2 bad usage or no server. */
#ifndef TREND_H
#define TREND_H

int trend_cmd(int argc, char **argv);

#endif
