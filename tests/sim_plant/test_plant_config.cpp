// test_plant_config.cpp - the plant's INI loader (sim_plant/plant_config.cpp) and parameter
// checks (sim_plant/plant_params.cpp).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <unistd.h>

#include "sim_plant/plant_config.hpp"
#include "sim_plant/plant_params.hpp"

// cmocka last: its fail() macro must not meet the C++ headers.
extern "C" {
#include "firmware/machine.h"

#include "og_test.h"
}

using og::plant::ConfigError;
using og::plant::load_plant_config;
using og::plant::PlantParams;

namespace {

// A temporary INI file holding text; removed by the destructor.
class TempIni {
  public:
    explicit TempIni(const std::string &text)
    {
        std::strcpy(path_, "/tmp/og-test-plant-XXXXXX");
        const int fd = mkstemp(path_);
        assert_true(fd >= 0);
        const ssize_t n = write(fd, text.data(), text.size());
        assert_true(n == (ssize_t)text.size());
        close(fd);
    }
    ~TempIni()
    {
        unlink(path_);
    }
    const char *path() const
    {
        return path_;
    }

  private:
    char path_[64];
};

// Load text and return the error message ("" when it loads).
std::string load_error(const std::string &text, std::string *path_out = nullptr)
{
    TempIni f(text);
    if (path_out != nullptr) {
        *path_out = f.path();
    }
    try {
        (void)load_plant_config(f.path());
    } catch (const ConfigError &e) {
        return e.what();
    }
    return "";
}

// Fail unless loading text is refused with "PATH:LINE: " and every piece in the message.
void expect_refused(const std::string &text, int line, const char *piece1, const char *piece2)
{
    std::string path;
    const std::string msg = load_error(text, &path);
    const std::string where = path + ":" + std::to_string(line) + ": ";
    const bool ok = msg.rfind(where, 0) == 0 && msg.find(piece1) != std::string::npos &&
                    (piece2 == nullptr || msg.find(piece2) != std::string::npos);
    if (!ok) {
        print_error("message '%s' lacks '%s' / '%s' / '%s'\n", msg.c_str(), where.c_str(), piece1,
                    piece2 == nullptr ? "" : piece2);
        fail();
    }
}

} // namespace

// (f) The shipped config/plant.ini loads and equals the built-in nominal defaults.
static void test_shipped_plant_ini_equals_nominal_defaults(void **state)
{
    (void)state;
    const PlantParams p = load_plant_config("config/plant.ini");
    assert_true(p == PlantParams{});
    assert_int_equal(p.substeps, 4);
    assert_near(p.encoder_inc_per_m, 960000.0, 0.0);
    assert_near(p.servo_period_s, 1e-3, 0.0);
}

// Every key the plant uses is set in config/plant.ini (so the file documents them all).
static void test_shipped_plant_ini_sets_every_used_key(void **state)
{
    (void)state;
    std::ifstream in("config/plant.ini");
    assert_true(in.good());
    std::set<std::string> present;
    std::string line;
    std::string section;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == ';') {
            continue;
        }
        if (line[0] == '[') {
            section = line.substr(1, line.find(']') - 1);
            continue;
        }
        const std::size_t eq = line.find('=');
        if (eq != std::string::npos) {
            std::string key = line.substr(0, eq);
            key.erase(key.find_last_not_of(" \t") + 1);
            present.insert(section + "." + key);
        }
    }
    const char *section_name = nullptr;
    const char *name = nullptr;
    bool used = false;
    int n_used = 0;
    for (std::size_t i = 0; og::plant::plant_config_key(i, &section_name, &name, &used); i++) {
        if (used) {
            n_used++;
            if (present.count(std::string(section_name) + "." + name) == 0) {
                print_error("config/plant.ini does not set [%s] %s\n", section_name, name);
                fail();
            }
        }
    }
    assert_int_equal(n_used, 30);
}

// The controller's config/orthoglide.ini is a valid plant file too (its controller-only keys
// and sections ignored) and describes the nominal plant.
static void test_controller_ini_loads_as_the_nominal_plant(void **state)
{
    (void)state;
    const PlantParams p = load_plant_config("config/orthoglide.ini");
    assert_true(p == PlantParams{});
}

// The plant's defaults are the controller's nominal machine (the shared fields).
static void test_plant_defaults_equal_controller_machine_defaults(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    const PlantParams p;
    const double tol = OG_TOL(0.0, 1e-6);
    assert_rel(p.leg_length_m, m.leg_length_m, tol, 0.0);
    for (int i = 0; i < 3; i++) {
        assert_rel(p.carriage_mass_kg(i), m.carriage_mass_kg[i], tol, 0.0);
        assert_rel(p.leg_mass_kg(i), m.leg_mass_kg[i], tol, 0.0);
        assert_rel(p.gravity_m_s2(i), m.gravity_m_s2[i], tol, 1.0);
        assert_rel(p.viscous_n_s_m(i), m.viscous_n_s_m[i], tol, 0.0);
        assert_rel(p.coulomb_n(i), m.coulomb_n[i], tol, 0.0);
    }
    assert_rel(p.platform_mass_kg, m.platform_mass_kg, tol, 0.0);
    assert_rel(p.rated_force_n, m.rated_force_n, tol, 0.0);
    assert_rel(p.force_max_permille, m.force_max_permille, tol, 0.0);
    assert_rel(p.encoder_inc_per_m, m.encoder_inc_per_m, tol, 0.0);
    assert_rel(p.servo_period_s, m.servo_period_s, tol, 0.0);
}

// Values reach their fields: one number fills all axes, three set x y z, units scaled, errors
// as vectors, and the breakaway force follows a Coulomb force given without it.
static void test_keys_reach_their_fields_with_units_and_axis_counts(void **state)
{
    (void)state;
    TempIni f("[geometry]\nleg_length_m = 0.8\n"
              "[dynamics]\ncarriage_mass_kg = 10 11 12\ncoulomb_n = 25\n"
              "[drive]\nencoder_inc_per_mm = 1000\ncurrent_lag_s = 0.0005\n"
              "force_quantum_permille = 2\n"
              "[servo]\nperiod_us = 500\n"
              "[integration]\nsubsteps = 8\n"
              "[errors]\nencoder_offset_m = 0.001\nleg_length_error_m = 0.001, -0.002, 0.003\n"
              "axis_origin_error_y_m = 0.001 0.002 0.003\n"
              "axis_direction_error_z_rad = 0.01 -0.02\n"
              "[path.thesis_circle]\nradius_m = 0.15\nanything = goes\n");
    const PlantParams p = load_plant_config(f.path());
    assert_near(p.leg_length_m, 0.8, 0.0);
    assert_true(p.carriage_mass_kg == Eigen::Vector3d(10, 11, 12));
    assert_true(p.coulomb_n == Eigen::Vector3d::Constant(25.0));
    assert_true(p.static_n == Eigen::Vector3d::Constant(25.0));
    assert_near(p.encoder_inc_per_m, 1e6, 0.0);
    assert_near(p.current_lag_s, 0.0005, 0.0);
    assert_int_equal(p.force_quantum_permille, 2);
    assert_near(p.servo_period_s, 500e-6, 1e-18);
    assert_int_equal(p.substeps, 8);
    assert_true(p.encoder_offset_m == Eigen::Vector3d::Constant(0.001));
    assert_true(p.leg_length_error_m == Eigen::Vector3d(0.001, -0.002, 0.003));
    assert_true(p.axis_origin_error_m.col(1) == Eigen::Vector3d(0.001, 0.002, 0.003));
    assert_true(p.axis_origin_error_m.col(0).isZero() && p.axis_origin_error_m.col(2).isZero());
    assert_near(p.axis_direction_error_rad(0, 2), 0.01, 0.0);
    assert_near(p.axis_direction_error_rad(1, 2), -0.02, 0.0);
    // Keys absent keep the base's value.
    PlantParams base;
    base.platform_mass_kg = 33.0;
    assert_near(load_plant_config(f.path(), base).platform_mass_kg, 33.0, 0.0);
}

// (f) Each kind of bad input is refused naming the file, the line, the key and the reason.
static void test_bad_input_is_refused_with_file_line_and_key(void **state)
{
    (void)state;
    expect_refused("[dynamics]\nplatform_mass_kg = 20\nplatfrom_mass_kg = 20\n", 3,
                   "[dynamics] platfrom_mass_kg = '20'", "unknown key");
    expect_refused("[geometry]\nleg_length_m = 0.775\n[geometyr]\nleg_length_m = 1\n", 4,
                   "[geometyr] leg_length_m", "unknown section");
    expect_refused("; comment\n[dynamics]\nviscous_n_s_m = 4O\n", 3,
                   "[dynamics] viscous_n_s_m = '4O'", "not a number");
    expect_refused("[dynamics]\nplatform_mass_kg = -1\n", 2, "[dynamics] platform_mass_kg",
                   "out of range");
    expect_refused("[errors]\nleg_length_error_m = 0.2\n", 2, "[errors] leg_length_error_m",
                   "out of range");
    expect_refused("[dynamics]\ngravity_m_s2 = 0 -9.81\n", 2, "[dynamics] gravity_m_s2",
                   "one or three");
    expect_refused("[errors]\naxis_origin_error_x_m = 0.001\n", 2,
                   "[errors] axis_origin_error_x_m", "three numbers");
    expect_refused("[errors]\naxis_direction_error_y_rad = 0.001 0 0\n", 2,
                   "[errors] axis_direction_error_y_rad", "expects two numbers");
    expect_refused("[integration]\nsubsteps = 4.5\n", 2, "[integration] substeps", "integer");
    expect_refused("[drive]\nrated_force_n = 1500\nrated_force_n = 1600\n", 3,
                   "[drive] rated_force_n = '1600'", "duplicate");
    expect_refused("[friction]\nstatic_n = nan\n", 2, "[friction] static_n", "not a number");
    expect_refused("[friction]\nstick_velocity_m_s =\n", 2, "[friction] stick_velocity_m_s",
                   "no value");
    expect_refused("[geometry]\nthis line has no equals sign\n", 2, "syntax error", nullptr);
    // Cross-field: reported at the line of the key it names.
    expect_refused("[friction]\nstatic_n = 10\n[dynamics]\ncoulomb_n = 30\n", 2,
                   "[friction] static_n = '10'", "below [dynamics] coulomb_n");
}

// A file that cannot be opened names itself.
static void test_missing_file_is_refused_with_its_name(void **state)
{
    (void)state;
    bool thrown = false;
    try {
        (void)load_plant_config("/nonexistent/plant.ini");
    } catch (const ConfigError &e) {
        thrown = std::strstr(e.what(), "/nonexistent/plant.ini: cannot open") != nullptr;
    }
    assert_true(thrown);
}

// Parameters built in code are checked too (the Plant and Model constructors call this).
static void test_inconsistent_params_are_refused_naming_the_key(void **state)
{
    (void)state;
    PlantParams p;
    p.platform_mass_kg = 0.0;
    auto issue = og::plant::find_param_issue(p);
    assert_true(issue.has_value() && std::strcmp(issue->key, "platform_mass_kg") == 0);
    p = PlantParams{};
    p.static_n(1) = 29.0;
    issue = og::plant::find_param_issue(p);
    assert_true(issue.has_value() && std::strcmp(issue->key, "static_n") == 0);
    p = PlantParams{};
    p.leg_length_error_m(2) = -1.0;
    issue = og::plant::find_param_issue(p);
    assert_true(issue.has_value() && std::strcmp(issue->key, "leg_length_error_m") == 0);
    p = PlantParams{};
    p.axis_origin_error_m(1, 2) = NAN;
    issue = og::plant::find_param_issue(p);
    assert_true(issue.has_value() && std::strcmp(issue->key, "axis_origin_error_z_m") == 0);
    bool thrown = false;
    try {
        og::plant::check_params(p);
    } catch (const ConfigError &e) {
        thrown = std::strstr(e.what(), "[errors] axis_origin_error_z_m") != nullptr;
    }
    assert_true(thrown);
    assert_false(og::plant::find_param_issue(PlantParams{}).has_value());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shipped_plant_ini_equals_nominal_defaults),
        cmocka_unit_test(test_shipped_plant_ini_sets_every_used_key),
        cmocka_unit_test(test_controller_ini_loads_as_the_nominal_plant),
        cmocka_unit_test(test_plant_defaults_equal_controller_machine_defaults),
        cmocka_unit_test(test_keys_reach_their_fields_with_units_and_axis_counts),
        cmocka_unit_test(test_bad_input_is_refused_with_file_line_and_key),
        cmocka_unit_test(test_missing_file_is_refused_with_its_name),
        cmocka_unit_test(test_inconsistent_params_are_refused_naming_the_key),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
