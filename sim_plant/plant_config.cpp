// plant_config.cpp - INI loader of the plant parameters (inih C API): a table of keys, strict
// numbers, ranges, line numbers from a counting reader.
#include "sim_plant/plant_config.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <ini.h>

namespace og::plant {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// How many numbers a key takes.
enum class Shape {
    scalar,   // exactly one
    per_axis, // one (all axes) or three (x y z)
    vec3,     // exactly three
    vec2,     // exactly two
};

// One key: where it lives, its shape and range (before scaling), how it is stored. store ==
// nullptr marks a controller key the plant accepts and ignores.
struct Key {
    const char *section;
    const char *name;
    Shape shape;
    double min, max;
    bool integer;
    double scale; // stored = value * scale
    void (*store)(PlantParams &p, const double *v);
};

void set3(Eigen::Vector3d &dst, const double *v)
{
    dst = Eigen::Vector3d(v[0], v[1], v[2]);
}

// clang-format off
const Key kKeys[] = {
    {"geometry", "leg_length_m", Shape::scalar, 0.05, 10.0, false, 1.0,
     [](PlantParams &p, const double *v) { p.leg_length_m = v[0]; }},
    {"geometry", "workspace_min_m", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"geometry", "workspace_max_m", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"geometry", "transmission_min", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"geometry", "transmission_max", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"joints", "q_min_m", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"joints", "q_max_m", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"joints", "qd_max_m_s", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"joints", "qdd_max_m_s2", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"dynamics", "carriage_mass_kg", Shape::per_axis, 1e-3, 1e4, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.carriage_mass_kg, v); }},
    {"dynamics", "leg_mass_kg", Shape::per_axis, 0.0, 1e4, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.leg_mass_kg, v); }},
    {"dynamics", "platform_mass_kg", Shape::scalar, 1e-3, 1e4, false, 1.0,
     [](PlantParams &p, const double *v) { p.platform_mass_kg = v[0]; }},
    {"dynamics", "gravity_m_s2", Shape::per_axis, -100.0, 100.0, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.gravity_m_s2, v); }},
    {"dynamics", "viscous_n_s_m", Shape::per_axis, 0.0, 1e6, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.viscous_n_s_m, v); }},
    {"dynamics", "coulomb_n", Shape::per_axis, 0.0, 1e5, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.coulomb_n, v); }},
    {"dynamics", "coulomb_smooth_m_s", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"friction", "static_n", Shape::per_axis, 0.0, 1e5, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.static_n, v); }},
    {"friction", "stick_velocity_m_s", Shape::scalar, 1e-9, 1e-2, false, 1.0,
     [](PlantParams &p, const double *v) { p.stick_velocity_m_s = v[0]; }},
    {"drive", "rated_force_n", Shape::scalar, 1.0, 1e6, false, 1.0,
     [](PlantParams &p, const double *v) { p.rated_force_n = v[0]; }},
    {"drive", "force_max_permille", Shape::scalar, 1.0, 32767.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.force_max_permille = static_cast<int>(v[0]); }},
    {"drive", "force_quantum_permille", Shape::scalar, 1.0, 1000.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.force_quantum_permille = static_cast<int>(v[0]); }},
    {"drive", "current_lag_s", Shape::scalar, 0.0, 0.1, false, 1.0,
     [](PlantParams &p, const double *v) { p.current_lag_s = v[0]; }},
    {"drive", "encoder_inc_per_mm", Shape::scalar, 1.0, 1e6, false, 1000.0,
     [](PlantParams &p, const double *v) { p.encoder_inc_per_m = v[0]; }},
    {"servo", "period_us", Shape::scalar, 100.0, 100000.0, false, 1e-6,
     [](PlantParams &p, const double *v) { p.servo_period_s = v[0]; }},
    {"servo", "omega_rad_s", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "saturation_budget_s", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "feedforward_lead_periods", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "restore_integral", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "following_error_max_m", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "tpdo_missing_max", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "overrun_fault_periods", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "heartbeat_timeout_ms", Shape::scalar, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "stop_force_max_permille", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"servo", "stop_zero_torque", Shape::per_axis, -kInf, kInf, false, 1.0, nullptr},
    {"integration", "substeps", Shape::scalar, 1.0, 10000.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.substeps = static_cast<int>(v[0]); }},
    {"errors", "encoder_offset_m", Shape::per_axis, -0.05, 0.05, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.encoder_offset_m, v); }},
    {"errors", "leg_length_error_m", Shape::per_axis, -0.05, 0.05, false, 1.0,
     [](PlantParams &p, const double *v) { set3(p.leg_length_error_m, v); }},
    {"errors", "axis_origin_error_x_m", Shape::vec3, -0.05, 0.05, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_origin_error_m.col(0) << v[0], v[1], v[2]; }},
    {"errors", "axis_origin_error_y_m", Shape::vec3, -0.05, 0.05, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_origin_error_m.col(1) << v[0], v[1], v[2]; }},
    {"errors", "axis_origin_error_z_m", Shape::vec3, -0.05, 0.05, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_origin_error_m.col(2) << v[0], v[1], v[2]; }},
    {"errors", "axis_direction_error_x_rad", Shape::vec2, -0.1, 0.1, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_direction_error_rad.col(0) << v[0], v[1]; }},
    {"errors", "axis_direction_error_y_rad", Shape::vec2, -0.1, 0.1, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_direction_error_rad.col(1) << v[0], v[1]; }},
    {"errors", "axis_direction_error_z_rad", Shape::vec2, -0.1, 0.1, false, 1.0,
     [](PlantParams &p, const double *v) { p.axis_direction_error_rad.col(2) << v[0], v[1]; }},
    {"indicator", "enabled", Shape::scalar, 0.0, 1.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.enabled = v[0] != 0.0; }},
    {"indicator", "node_id", Shape::scalar, 1.0, 127.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.node_id = static_cast<int>(v[0]); }},
    {"indicator", "resolution_m", Shape::scalar, 1e-6, 1e-3, false, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.resolution_m = v[0]; }},
    {"indicator", "noise_m", Shape::scalar, 0.0, 1e-3, false, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.noise_m = v[0]; }},
    {"indicator", "seed", Shape::scalar, 0.0, 9007199254740991.0, true, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.seed = static_cast<uint64_t>(v[0]); }},
    {"indicator", "travel_m", Shape::scalar, 1e-4, 0.1, false, 1.0,
     [](PlantParams &p, const double *v) { p.indicator.travel_m = v[0]; }},
};
// clang-format on

constexpr std::size_t kNumKeys = sizeof(kKeys) / sizeof(kKeys[0]);

// Sections of the controller's file the plant has no use for at all (any key accepted).
// The controller's sections that describe nothing of the machine's physics: the thesis path,
// the G-code interpreter's work offsets, program limits, spindle mode and tool table.
bool ignored_section(const char *section)
{
    return std::strncmp(section, "path.", 5) == 0 || std::strcmp(section, "work_offsets") == 0 ||
           std::strcmp(section, "program") == 0 || std::strcmp(section, "spindle") == 0 ||
           std::strcmp(section, "tools") == 0;
}

// Line-counting reader: inih calls the handler right after reading the line it belongs to.
struct Reader {
    FILE *file;
    int line;
};

char *read_line(char *str, int num, void *stream)
{
    Reader *r = static_cast<Reader *>(stream);
    char *s = std::fgets(str, num, r->file);
    if (s != nullptr) {
        r->line++;
    }
    return s;
}

// Parser state: the parameters being filled, where each key was set, the first failure.
struct Parse {
    PlantParams params;
    const Reader *reader = nullptr;
    int key_line[kNumKeys] = {};
    std::string key_value[kNumKeys];
    bool failed = false;
    int fail_line = 0;
    std::string message;
};

int fail(Parse &ps, const char *section, const char *name, const char *value,
         const std::string &reason)
{
    if (!ps.failed) {
        ps.failed = true;
        ps.fail_line = ps.reader->line;
        ps.message = std::string("[") + section + "] " + name + " = '" + value + "': " + reason;
    }
    return 0;
}

// Strict decimal numbers separated by spaces, tabs or commas; at most max_n of them. Returns
// the count, -1 for a token that is not a finite number, -2 for too many numbers.
int parse_numbers(const char *s, double *out, int max_n)
{
    int n = 0;
    while (*s != '\0') {
        while (*s == ' ' || *s == '\t' || *s == ',') {
            s++;
        }
        if (*s == '\0') {
            break;
        }
        if (n == max_n) {
            return -2;
        }
        char *end = nullptr;
        errno = 0;
        const double v = std::strtod(s, &end);
        if (end == s || errno == ERANGE || !std::isfinite(v) ||
            (*end != '\0' && *end != ' ' && *end != '\t' && *end != ',')) {
            return -1;
        }
        out[n++] = v;
        s = end;
    }
    return n;
}

int handler(void *user, const char *section, const char *name, const char *value)
{
    Parse &ps = *static_cast<Parse *>(user);
    if (ignored_section(section)) {
        return 1;
    }
    std::size_t k = 0;
    bool section_known = false;
    for (; k < kNumKeys; k++) {
        if (std::strcmp(section, kKeys[k].section) == 0) {
            section_known = true;
            if (std::strcmp(name, kKeys[k].name) == 0) {
                break;
            }
        }
    }
    if (k == kNumKeys) {
        return fail(ps, section, name, value, section_known ? "unknown key" : "unknown section");
    }
    const Key &key = kKeys[k];
    if (ps.key_line[k] != 0) {
        char buf[64];
        std::snprintf(buf, sizeof(buf), "duplicate key (first on line %d)", ps.key_line[k]);
        return fail(ps, section, name, value, buf);
    }

    // Count: one value fills all three axes of a per-axis key.
    double v[3] = {0.0, 0.0, 0.0};
    const int n = parse_numbers(value, v, 3);
    if (n == -1) {
        return fail(ps, section, name, value, "not a number");
    }
    const int want = key.shape == Shape::vec3 ? 3 : (key.shape == Shape::vec2 ? 2 : 1);
    if (n == 0) {
        return fail(ps, section, name, value, "no value");
    }
    if (key.shape == Shape::per_axis) {
        if (n != 1 && n != 3) {
            return fail(ps, section, name, value, "expects one or three numbers (x y z)");
        }
        if (n == 1) {
            v[1] = v[2] = v[0];
        }
    } else if (n != want) {
        const char *what = want == 1 ? "expects one number"
                           : want == 2 ? "expects two numbers (angles toward the next two axes)"
                                       : "expects three numbers (x y z)";
        return fail(ps, section, name, value, what);
    }
    const int count = key.shape == Shape::vec2 ? 2 : (key.shape == Shape::scalar ? 1 : 3);
    for (int i = 0; i < count; i++) {
        if (v[i] < key.min || v[i] > key.max) {
            char buf[96];
            std::snprintf(buf, sizeof(buf), "out of range [%g, %g]", key.min, key.max);
            return fail(ps, section, name, value, buf);
        }
        if (key.integer && v[i] != std::floor(v[i])) {
            return fail(ps, section, name, value, "expects an integer");
        }
        v[i] *= key.scale;
    }
    ps.key_line[k] = ps.reader->line;
    ps.key_value[k] = value;
    if (key.store != nullptr) {
        key.store(ps.params, v);
    }
    return 1;
}

std::size_t key_index(const char *section, const char *name)
{
    for (std::size_t k = 0; k < kNumKeys; k++) {
        if (std::strcmp(section, kKeys[k].section) == 0 && std::strcmp(name, kKeys[k].name) == 0) {
            return k;
        }
    }
    return kNumKeys;
}

} // namespace

bool plant_config_key(std::size_t i, const char **section, const char **name, bool *used)
{
    if (i >= kNumKeys) {
        return false;
    }
    if (section != nullptr) {
        *section = kKeys[i].section;
    }
    if (name != nullptr) {
        *name = kKeys[i].name;
    }
    if (used != nullptr) {
        *used = kKeys[i].store != nullptr;
    }
    return true;
}

PlantParams load_plant_config(const std::string &path, const PlantParams &base)
{
    FILE *f = std::fopen(path.c_str(), "r");
    if (f == nullptr) {
        const int e = errno;
        throw ConfigError(path + ": cannot open: " + std::strerror(e));
    }
    Parse ps;
    ps.params = base;
    Reader reader{f, 0};
    ps.reader = &reader;
    const int rc = ini_parse_stream(read_line, &reader, handler, &ps);
    std::fclose(f);

    // inih returns the first line it could not parse; the handler reports the first refused key.
    if (rc < 0) {
        throw ConfigError(path + ": cannot read");
    }
    if (ps.failed && (rc == 0 || ps.fail_line <= rc)) {
        throw ConfigError(path + ":" + std::to_string(ps.fail_line) + ": " + ps.message);
    }
    if (rc > 0) {
        throw ConfigError(path + ":" + std::to_string(rc) + ": syntax error");
    }

    // The breakaway force follows the Coulomb force unless the file gives it.
    const std::size_t k_static = key_index("friction", "static_n");
    const std::size_t k_coulomb = key_index("dynamics", "coulomb_n");
    if (ps.key_line[k_static] == 0 && ps.key_line[k_coulomb] != 0) {
        ps.params.static_n = ps.params.coulomb_n;
    }

    // Cross-field consistency, reported at the line of the key it names.
    if (auto bad = find_param_issue(ps.params)) {
        const std::size_t k = key_index(bad->section, bad->key);
        std::string where = path;
        std::string what = std::string("[") + bad->section + "] " + bad->key;
        if (k < kNumKeys && ps.key_line[k] != 0) {
            where += ":" + std::to_string(ps.key_line[k]);
            what += " = '" + ps.key_value[k] + "'";
        } else {
            what += " (not in the file)";
        }
        throw ConfigError(where + ": " + what + ": " + bad->reason);
    }
    return ps.params;
}

} // namespace og::plant
