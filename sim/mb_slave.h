/* mb_slave.h - a Modbus slave (TCP or RTU) on a thread of its own, serving a register bank that
 * its owner updates: the device side, for the device simulator and for the tests of the backend.
 * Faults can be injected at any time: stop answering, answer late, answer with an exception,
 * drop the connection (TCP), send a corrupt frame (RTU). */
#ifndef MB_SLAVE_H
#define MB_SLAVE_H

#include <stddef.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#define MB_SLAVE_REGS 256

enum mb_fault { MBF_NONE, MBF_SILENT, MBF_LATE, MBF_EXCEPTION, MBF_DROP, MBF_BAD_CRC };

struct mb_slave {
    int tcp; /* 1: TCP, 0: RTU */
    char host[64];
    int port; /* TCP: 0 takes a free port, which mb_slave_start writes back here */
    char device[128];
    bool on_fd; /* RTU: serve on fd (a pseudo-terminal's master side), not on device */
    int fd;     /* with on_fd; the owner closes it after mb_slave_stop */
    int baud;
    int unit_id; /* RTU: the address it answers; TCP: any */
    /* Writes (FC 5, 6, 15, 16, 22, 23): refused with ILLEGAL FUNCTION unless on_write is set;
     * then FC 16 is offered to it (address, words) and FC 6 as one word, and it answers 0 to
     * accept (the bank takes the words) or a Modbus exception code to refuse. */
    int (*on_write)(void *user, int address, const uint16_t *words, int n);
    void *write_user;
    pthread_mutex_t lock; /* guards the bank */
    void *map;            /* modbus_mapping_t */
    atomic_int fault;     /* enum mb_fault */
    atomic_int late_ms;
    atomic_ulong requests, replies;
    atomic_bool stop;
    pthread_t thread;
    void *ctx;
    int listen_fd;
    bool running;
};

/* Starts the slave; the bank has MB_SLAVE_REGS holding and input registers. Returns 0, or -1
 * with a message. A TCP slave listens before this returns (so clients can connect at once);
 * with port 0 it listens on a free port the kernel chooses and sets port to it. */
int mb_slave_start(struct mb_slave *s, char *err, size_t errlen);
void mb_slave_stop(struct mb_slave *s);

/* Writes registers of the bank (holding and input alike). */
void mb_slave_set(struct mb_slave *s, int address, const uint16_t *words, int n);
void mb_slave_fault(struct mb_slave *s, int fault, int late_ms);

#endif
