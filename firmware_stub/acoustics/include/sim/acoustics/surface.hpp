#pragma once
// Acoustic (and optical) model of a floor surface, loaded from fixtures/surfaces/*.json.
// docs/physics.md §2.4: a specular part R·exp(−2k²σ_h²) and a diffuse part from scatterers fixed in
// the floor frame whose mean peak power sits diffuse_level_db below a table (R = 1) echo.

#include <string>

#include <nlohmann/json_fwd.hpp>

namespace rig::sim {

struct Surface {
  std::string name;
  double reflection = 0.995;         ///< pressure reflection coefficient R of the flat part
  double roughness_rms_m = 0.0;      ///< σ_h; sets the Kirchhoff coherent factor
  double diffuse_level_db = -200.0;  ///< mean diffuse peak power re a table echo; ≤ -100: none
  double scatterer_density_per_m2 = 4e4;
  double footprint_radius_m = 0.3;  ///< scatterers farther than this from the sensors are culled
  double obliquity_exponent = 1.0;  ///< n in (cos θ_tx · cos θ_rx)^n for scatterers
  double optical_texture = 0.5;     ///< 0 featureless .. 1 feature-rich (flow-deck model)
  bool has_diffuse() const { return diffuse_level_db > -100.0; }
};

/// Throws std::runtime_error naming the file and field on bad input.
Surface load_surface(const std::string& path);
Surface surface_from_json(const nlohmann::json& j, const std::string& origin);

}  // namespace rig::sim
