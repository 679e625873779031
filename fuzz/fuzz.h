/* fuzz.h - shared by the fuzz harnesses. Each harness defines LLVMFuzzerTestOneInput; built with
 * clang's -fsanitize=fuzzer it is a libFuzzer target (fuzz/run.sh), and linked with
 * replay_main.c it replays the seed corpus and the kept reproducers as a ctest test. A broken
 * invariant aborts, which both report as a crash with the input that caused it. */
#ifndef FUZZ_H
#define FUZZ_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_CHECK(cond)                                                                           \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            fprintf(stderr, "fuzz: %s:%d: invariant broken: %s\n", __FILE__, __LINE__, #cond);     \
            abort();                                                                               \
        }                                                                                          \
    } while (0)

#endif
