/* fuzz_ini.c - the INI configuration file: any bytes are read as a config. It loads or is refused
 * with a message that names the file; a loaded one is finalized or refused the same way, and
 * every parameter of a finalized one formats and sets back to itself. */
#include "fuzz.h"

#include <string.h>

#include "params.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct accum_config c, again;
    config_defaults(&c);
    /* fmemopen refuses an empty buffer: an empty input is read from /dev/null */
    char *buf = malloc(size + 1);
    if (!buf)
        return 0;
    memcpy(buf, data, size);
    buf[size] = '\0';
    FILE *f = size ? fmemopen(buf, size, "r") : fopen("/dev/null", "r");
    FUZZ_CHECK(f != NULL);
    char err[512] = "";
    int rc = config_load_ini_stream(&c, f, "fuzz.ini", err, sizeof err);
    fclose(f);
    free(buf);
    if (rc != 0) {
        FUZZ_CHECK(!strncmp(err, "fuzz.ini", 8));
        return 0;
    }
    if (config_finalize(&c, err, sizeof err) != 0) {
        FUZZ_CHECK(err[0] != '\0');
        return 0;
    }
    /* What a finalized config prints reads back as the same. */
    again = c;
    for (size_t i = 0; i < param_count; i++) {
        const struct param_def *p = &param_table[i];
        if (p->on_set)
            continue; /* a preset's choice would rewrite the map set after it */
        char text[300], back[300];
        param_format(&c, p, text, sizeof text);
        FUZZ_CHECK(param_set(&again, p->name, text, err, sizeof err) == 0);
        param_format(&again, p, back, sizeof back);
        FUZZ_CHECK(!strcmp(text, back));
    }
    return 0;
}
