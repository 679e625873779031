/* mb_slave.c - see mb_slave.h. */
#define _GNU_SOURCE
#include "mb_slave.h"
#include "rt.h"

#include <arpa/inet.h>
#include <errno.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) == -1 && errno == EINTR) {
    }
}

/* One request: answer it as the fault state says. Returns -1 when the connection is gone. */
static int serve_one(struct mb_slave *s, modbus_t *ctx, uint8_t *q, int len)
{
    atomic_fetch_add(&s->requests, 1);
    int fault = atomic_load(&s->fault);
    switch (fault) {
    case MBF_SILENT:
        return 0;
    case MBF_DROP:
        return -1;
    case MBF_LATE:
        sleep_ms(atomic_load(&s->late_ms));
        break;
    case MBF_EXCEPTION:
        modbus_reply_exception(ctx, q, MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE);
        atomic_fetch_add(&s->replies, 1);
        return 0;
    case MBF_BAD_CRC: {
        /* A reply whose CRC is wrong: the header of a read reply and garbage. */
        uint8_t junk[7] = {(uint8_t)s->unit_id, q[1], 2, 0x12, 0x34, 0xde, 0xad};
        if (write(modbus_get_socket(ctx), junk, sizeof junk) < 0)
            return -1;
        atomic_fetch_add(&s->replies, 1);
        return 0;
    }
    default:
        break;
    }
    int h = modbus_get_header_length(ctx);
    int fc = len > h ? q[h] : 0;
    if (fc == 5 || fc == 6 || fc == 15 || fc == 16 || fc == 22 || fc == 23) {
        int ex = MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
        if (s->on_write && (fc == 6 || fc == 16) && len >= h + 5) {
            int addr = (q[h + 1] << 8) | q[h + 2];
            uint16_t w[125];
            int n = 0;
            if (fc == 6) {
                w[0] = (uint16_t)((q[h + 3] << 8) | q[h + 4]);
                n = 1;
            } else if (len >= h + 6) {
                n = (q[h + 3] << 8) | q[h + 4];
                if (n < 1 || n > 123 || len < h + 6 + 2 * n)
                    n = 0;
                for (int i = 0; i < n; i++)
                    w[i] = (uint16_t)((q[h + 6 + 2 * i] << 8) | q[h + 7 + 2 * i]);
            }
            ex = n > 0 ? s->on_write(s->write_user, addr, w, n)
                       : MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        }
        if (ex != 0) {
            modbus_reply_exception(ctx, q, (unsigned)ex);
            atomic_fetch_add(&s->replies, 1);
            return 0;
        }
    }
    pthread_mutex_lock(&s->lock);
    int rc = modbus_reply(ctx, q, len, (modbus_mapping_t *)s->map);
    pthread_mutex_unlock(&s->lock);
    if (rc >= 0)
        atomic_fetch_add(&s->replies, 1);
    return rc < 0 ? -1 : 0;
}

static void *tcp_thread(void *arg)
{
    struct mb_slave *s = arg;
    modbus_t *ctx = s->ctx;
    uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
    while (!atomic_load(&s->stop)) {
        fd_set rd;
        FD_ZERO(&rd);
        FD_SET(s->listen_fd, &rd);
        struct timeval tv = {0, 20000};
        if (select(s->listen_fd + 1, &rd, NULL, NULL, &tv) <= 0)
            continue;
        int fd = modbus_tcp_accept(ctx, &s->listen_fd);
        if (fd < 0)
            continue;
        modbus_set_indication_timeout(ctx, 0, 20000); /* a wait that sees stop */
        while (!atomic_load(&s->stop)) {
            int len = modbus_receive(ctx, q);
            if (len == 0)
                continue;
            if (len < 0) {
                if (errno == ETIMEDOUT)
                    continue;
                break; /* the client went */
            }
            if (serve_one(s, ctx, q, len) < 0)
                break;
        }
        close(fd);
        modbus_set_socket(ctx, -1);
    }
    return NULL;
}

static void *rtu_thread(void *arg)
{
    struct mb_slave *s = arg;
    modbus_t *ctx = s->ctx;
    uint8_t q[MODBUS_RTU_MAX_ADU_LENGTH];
    modbus_set_indication_timeout(ctx, 0, 20000);
    while (!atomic_load(&s->stop)) {
        int len = modbus_receive(ctx, q);
        if (len <= 0)
            continue; /* timeout, or a frame for another address, or garbage */
        serve_one(s, ctx, q, len);
    }
    return NULL;
}

int mb_slave_start(struct mb_slave *s, char *err, size_t errlen)
{
    pthread_mutex_init(&s->lock, NULL);
    atomic_init(&s->fault, MBF_NONE);
    atomic_init(&s->late_ms, 0);
    atomic_init(&s->requests, 0);
    atomic_init(&s->replies, 0);
    atomic_init(&s->stop, false);
    s->map = modbus_mapping_new(0, 0, MB_SLAVE_REGS, MB_SLAVE_REGS);
    if (!s->map) {
        snprintf(err, errlen, "slave: cannot allocate the register bank");
        return -1;
    }
    modbus_t *ctx;
    if (s->tcp) {
        ctx = modbus_new_tcp(s->host, s->port);
        if (!ctx)
            goto fail_ctx;
        s->listen_fd = modbus_tcp_listen(ctx, 4);
        if (s->listen_fd < 0) {
            snprintf(err, errlen, "slave: cannot listen on %s:%d: %s", s->host, s->port,
                     modbus_strerror(errno));
            modbus_free(ctx);
            modbus_mapping_free(s->map);
            return -1;
        }
        if (s->port == 0) {
            /* Port 0: the kernel's choice of a free port, told back in s->port. */
            struct sockaddr_in a;
            socklen_t alen = sizeof a;
            if (getsockname(s->listen_fd, (struct sockaddr *)&a, &alen) != 0) {
                snprintf(err, errlen, "slave: getsockname: %s", strerror(errno));
                close(s->listen_fd);
                modbus_free(ctx);
                modbus_mapping_free(s->map);
                return -1;
            }
            s->port = ntohs(a.sin_port);
        }
    } else if (s->on_fd) {
        /* The descriptor is open and raw already: libmodbus only reads and writes it. */
        ctx = modbus_new_rtu("pty", s->baud > 0 ? s->baud : 19200, 'N', 8, 1);
        if (!ctx)
            goto fail_ctx;
        modbus_set_slave(ctx, s->unit_id);
        modbus_set_socket(ctx, s->fd);
    } else {
        ctx = modbus_new_rtu(s->device, s->baud, 'N', 8, 1);
        if (!ctx)
            goto fail_ctx;
        modbus_set_slave(ctx, s->unit_id);
        if (modbus_connect(ctx) != 0) {
            snprintf(err, errlen, "slave: cannot open %s: %s", s->device, modbus_strerror(errno));
            modbus_free(ctx);
            modbus_mapping_free(s->map);
            return -1;
        }
    }
    s->ctx = ctx;
    if (rt_thread_create(&s->thread, "accum-mbslave", s->tcp ? tcp_thread : rtu_thread, s) != 0) {
        snprintf(err, errlen, "slave: cannot start its thread");
        return -1;
    }
    s->running = true;
    return 0;
fail_ctx:
    snprintf(err, errlen, "slave: cannot create the context: %s", modbus_strerror(errno));
    modbus_mapping_free(s->map);
    return -1;
}

void mb_slave_stop(struct mb_slave *s)
{
    if (!s->running)
        return;
    atomic_store(&s->stop, true);
    pthread_join(s->thread, NULL);
    if (s->tcp && s->listen_fd >= 0)
        close(s->listen_fd);
    if (!s->tcp && s->on_fd)
        modbus_set_socket((modbus_t *)s->ctx, -1); /* the owner's descriptor */
    modbus_close((modbus_t *)s->ctx);
    modbus_free((modbus_t *)s->ctx);
    modbus_mapping_free((modbus_mapping_t *)s->map);
    pthread_mutex_destroy(&s->lock);
    s->running = false;
}

void mb_slave_set(struct mb_slave *s, int address, const uint16_t *words, int n)
{
    modbus_mapping_t *m = s->map;
    pthread_mutex_lock(&s->lock);
    for (int i = 0; i < n && address + i < MB_SLAVE_REGS; i++) {
        m->tab_registers[address + i] = words[i];
        m->tab_input_registers[address + i] = words[i];
    }
    pthread_mutex_unlock(&s->lock);
}

void mb_slave_fault(struct mb_slave *s, int fault, int late_ms)
{
    atomic_store(&s->late_ms, late_ms);
    atomic_store(&s->fault, fault);
}
