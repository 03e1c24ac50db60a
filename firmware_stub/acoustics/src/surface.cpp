#include "sim/acoustics/surface.hpp"

#include <fstream>
#include <sstream>

#include "protocols/json_fields.hpp"

namespace rig::sim {
using protocols::JsonReader;
using protocols::read_json_file;

Surface surface_from_json(const nlohmann::json& j, const std::string& origin) {
  JsonReader r(j, origin);
  r.only({"name", "description", "reflection", "roughness_rms_mm", "diffuse_level_db", "scatterer_density_per_m2",
          "footprint_radius_m", "obliquity_exponent", "optical_texture"});
  Surface s;
  s.name = r.string("name");
  s.reflection = r.number("reflection", 0.0, 1.0);
  s.roughness_rms_m = r.number("roughness_rms_mm", 0.0, 0.0, 10.0) * 1e-3;
  s.diffuse_level_db = r.number("diffuse_level_db", -200.0, -200.0, 0.0);
  s.scatterer_density_per_m2 = r.number("scatterer_density_per_m2", 4e4, 1e2, 1e6);
  s.footprint_radius_m = r.number("footprint_radius_m", 0.3, 0.05, 1.0);
  s.obliquity_exponent = r.number("obliquity_exponent", 1.0, 0.0, 20.0);
  s.optical_texture = r.number("optical_texture", 0.5, 0.0, 1.0);
  return s;
}

Surface load_surface(const std::string& path) {
  return surface_from_json(read_json_file(path), path);
}

}  // namespace rig::sim
