/* og_config.h - controller configuration: the machine model, the servo and the thesis path,
 * loaded from an INI file (config/orthoglide.ini) with inih. */
#ifndef OG_CONFIG_H
#define OG_CONFIG_H

#include <stddef.h>

#include "firmware/gcode.h"
#include "firmware/machine.h"
#include "firmware/servo.h"
#include "firmware/trajectory.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Tools a tool table file may hold. */
#define OG_CONFIG_MAX_TOOLS 256

typedef struct og_config {
    og_machine machine;
    og_thesis_circle circle;
    og_real omega_rad_s;  /* computed-torque bandwidth (triple pole at -omega) */
    og_real sat_budget_s; /* force saturation allowed before a fault, 0 = no limit */
    og_real feedforward_lead_periods; /* the feedforward's sample lead (servo periods) */
    int restore_integral; /* 1: a motion starts with the integral its previous one ended with */
    og_real following_error_max_m; /* servo fault above this joint following error */
    int tpdo_missing_max;          /* consecutive cycles without a drive's TPDO1: fault */
    int overrun_fault_periods;     /* a cycle this many periods late: servo overrun fault */
    int heartbeat_timeout_ms;      /* heartbeat consumer time of the master (each drive) and of
                                    * each drive (the master), 0x1016; producers at 100 ms */
    og_real stop_force_max_permille[3]; /* safe stop after a fault: bound of each axis's command */
    int stop_zero_torque[3];       /* 1: zero torque on that axis after a fault (its drive brakes)
                                    * instead of the gravity hold with damping (servo.h) */
    /* the G-code interpreter (docs/gcode.md) */
    og_real work_offset_m[OG_GCODE_N_COORD][3]; /* [work_offsets] g54_m .. g59_3_m */
    og_real min_feed_m_s;    /* [program] min_feed_mm_min */
    double max_duration_s;   /* [program] max_duration_s (24 h), 0 = no limit */
    int spindle_external;    /* [spindle] mode = external (1) or none (0) */
    char tool_table[256];    /* [tools] table = FILE, as resolved ("" none) */
    og_gcode_tool tools[OG_CONFIG_MAX_TOOLS];
    size_t n_tools;
} og_config;

/* Fill c with the built-in defaults (the same values as config/orthoglide.ini). */
void og_config_defaults(og_config *c);

/* Load the INI file path over the values already in c. Keys absent from the file keep their
 * value. Besides the numeric keys: [spindle] mode = none | external, and [tools] table = FILE
 * (a tool table, og_config_load_tools; a relative FILE is relative to this INI's folder). On
 * error c is left unchanged and err (err_len bytes) holds
 * "FILE:LINE: [section] key = value: reason".
 * Returns 0, -ENOENT/-EACCES... (cannot open), -EINVAL (syntax, unknown section or key, bad
 * number, out of range, duplicate key, inconsistent machine). */
int og_config_load(const char *path, og_config *c, char *err, size_t err_len);

/* The servo's configuration from c: gains, supervision limits, the safe stop. */
void og_config_servo(const og_config *c, og_servo_config *s);

/* The interpreter's setup from c (work offsets, the tool table pointing into c, the spindle
 * mode, the minimum feed): valid while c is. */
void og_config_gcode_setup(const og_config *c, og_gcode_setup *s);

/* Read a LinuxCNC-style tool table (one tool a line: T<number> P<pocket> Z<length mm>
 * [D<diameter mm>] [;comment]; blank and ';' lines skipped) into tools (cap entries), *n of
 * them. On error nothing is kept and err (err_len bytes) says "FILE:LINE: field 'value':
 * reason". Returns 0, -errno (cannot open), -EINVAL (syntax, a word other than T P Z D, a
 * duplicate tool, more than cap tools, a value out of range). */
int og_config_load_tools(const char *path, og_gcode_tool *tools, size_t cap, size_t *n, char *err,
                         size_t err_len);

/* Number of INI keys the loader knows. */
size_t og_config_key_count(void);

/* Name of key i (NULL past the end); *section (may be NULL) gets its section and *count (may be
 * NULL) 1 for a scalar, 3 for a per-axis key. For documentation and tests. */
const char *og_config_key(size_t i, const char **section, int *count);

#ifdef __cplusplus
}
#endif

#endif
