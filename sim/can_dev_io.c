/* can_dev_io.c - see can_dev_io.h. */
#include "can_dev_io.h"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

int can_dev_socket(const char *ifname, char *err, size_t errlen)
{
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        snprintf(err, errlen, "no CAN socket (does the kernel have CAN?): %s", strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    struct sockaddr_can addr = {.can_family = AF_CAN};
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(err, errlen, "no CAN interface '%s': %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(err, errlen, "bind to '%s': %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

int can_dev_recv(int fd, struct co_frame *out)
{
    struct can_frame f;
    if (recv(fd, &f, sizeof f, MSG_DONTWAIT) != (ssize_t)sizeof f)
        return -1;
    if (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))
        return 0;
    out->id = f.can_id & CAN_SFF_MASK;
    out->len = f.can_dlc > 8 ? 8 : f.can_dlc;
    memcpy(out->data, f.data, 8);
    return 1;
}

int can_dev_send(int fd, const struct co_frame *x)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = x->id;
    f.can_dlc = x->len;
    memcpy(f.data, x->data, 8);
    return send(fd, &f, sizeof f, MSG_DONTWAIT) == (ssize_t)sizeof f ? 0 : -1;
}
