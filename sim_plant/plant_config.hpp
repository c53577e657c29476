// plant_config.hpp - load the true machine's parameters from an INI file (config/plant.ini).
//
// The file uses the controller's sections and keys (config/orthoglide.ini: [geometry],
// [dynamics], [drive], [servo], and [joints], [path.*] which the plant accepts and ignores) for
// the true values, plus [errors], [friction] and [integration] and two [drive] keys of its own,
// and [indicator], the dial indicator node of og-plant (docs/drive-sim.md).
// A per-axis key takes one value (all axes) or three (x y z); numbers are separated by spaces,
// tabs or commas. docs/plant.md lists every key.
#ifndef OG_PLANT_CONFIG_HPP
#define OG_PLANT_CONFIG_HPP

#include <cstddef>
#include <string>

#include "sim_plant/plant_params.hpp"

namespace og::plant {

// Read path over base (keys absent from the file keep base's value; when the file sets
// [dynamics] coulomb_n but not [friction] static_n, the breakaway force follows coulomb_n).
// Throws ConfigError "FILE:LINE: [section] key = 'value': reason" on a syntax error, an unknown
// section or key, a duplicate key, a bad number, a wrong count, a value out of range, or an
// inconsistent parameter set; nothing is returned then.
PlantParams load_plant_config(const std::string &path, const PlantParams &base = PlantParams{});

// The keys the loader knows, for documentation and tests: key i's section, name, and whether
// the plant uses it (false: accepted for the controller's sake and ignored). Returns false past
// the end.
bool plant_config_key(std::size_t i, const char **section, const char **name, bool *used);

} // namespace og::plant

#endif
