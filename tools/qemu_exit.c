/* qemu_exit STATUS - leave the qemu harness: writes STATUS to the isa-debug-exit port 0xf4, and
 * qemu exits with 2 * STATUS + 1 (1: the guest passed). */
#include <stdio.h>
#include <stdlib.h>
#include <sys/io.h>

int main(int argc, char **argv)
{
    int status = argc > 1 ? atoi(argv[1]) : 1;
    if (ioperm(0xf4, 1, 1) != 0) {
        perror("qemu_exit: ioperm");
        return 1;
    }
    outb((unsigned char)status, 0xf4);
    return 0;
}
