/* hal.c - see hal.h: what every backend shares. */
#include "hal.h"

const char *hal_status_name(int status)
{
    switch (status) {
    case HAL_OK:
        return "ok";
    case HAL_NO_DATA:
        return "no-data";
    case HAL_BAD:
        return "bad";
    case HAL_FAULT:
        return "fault";
    case HAL_ABSENT:
        return "absent";
    }
    return "?";
}
