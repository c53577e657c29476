/* app_refusal.c - og_app_start's refusals in words (app.h). A file of its own: its strings are
 * linked only into an image that prints them (the Linux port), not into one that does not (the
 * MCU images: a string literal goes to its file's one string section, kept whole). */
#include "app.h"

const char *og_app_refusal_name(enum og_app_refusal r)
{
    switch (r) {
    case OG_APP_REFUSED_NONE:
        return "none";
    case OG_APP_REFUSED_CANOPEN:
        return "the CANopen configuration is not valid (node ids, bit rate, SYNC period, "
               "heartbeat times or PDO mappings: og_co_cfg_validate)";
    case OG_APP_REFUSED_PERIOD:
        return "the servo period is not positive";
    case OG_APP_REFUSED_TPDO1:
        return "no TPDO1 (position and velocity actual, 0x6064 and 0x606C) among the PDOs";
    case OG_APP_REFUSED_FX_CLOCK:
        return "the servo period or the feedforward lead (servo feedforward_lead_periods) does "
               "not fit the fixed build's clock";
    case OG_APP_REFUSED_FX_IN_POSITION:
        return "the MDI in-position tolerances do not fit the fixed build's formats (4 m, 32 m/s)";
    }
    return "unknown";
}
