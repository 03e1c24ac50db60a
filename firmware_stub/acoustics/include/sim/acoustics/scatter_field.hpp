#pragma once
// Point scatterers fixed in the floor frame (docs/physics.md §2.4 "Diffuse echo"): uniform positions at
// a given density, complex Gaussian amplitudes g ~ CN(0, 1). Generated lazily in 0.1 m tiles from
// (seed, surface salt, tile index), so the field is the same wherever and whenever the drone
// passes over it, and only tiles under the beam footprint are ever built.
// Not thread-safe (the tile cache mutates on first use); owned by one IqModel.

#include <complex>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace rig::sim {

struct Scatterer {
  float x, y;
  std::complex<float> g;
};

class ScatterField {
 public:
  static constexpr double kTile = 0.1;  // m

  ScatterField(uint64_t seed, double density_per_m2) : seed_(seed), density_(density_per_m2) {}

  /// Calls f(const Scatterer&) for every scatterer within `radius` of (cx, cy).
  template <class F>
  void for_each_near(double cx, double cy, double radius, F&& f) {
    const auto ix0 = static_cast<int64_t>(std::floor((cx - radius) / kTile));
    const auto ix1 = static_cast<int64_t>(std::floor((cx + radius) / kTile));
    const auto iy0 = static_cast<int64_t>(std::floor((cy - radius) / kTile));
    const auto iy1 = static_cast<int64_t>(std::floor((cy + radius) / kTile));
    const float r2 = static_cast<float>(radius * radius);
    const float fx = static_cast<float>(cx), fy = static_cast<float>(cy);
    for (int64_t ix = ix0; ix <= ix1; ++ix) {
      for (int64_t iy = iy0; iy <= iy1; ++iy) {
        for (const Scatterer& s : tile(ix, iy)) {
          const float dx = s.x - fx, dy = s.y - fy;
          if (dx * dx + dy * dy <= r2) f(s);
        }
      }
    }
  }

  std::size_t tiles_built() const { return tiles_.size(); }

 private:
  const std::vector<Scatterer>& tile(int64_t ix, int64_t iy);

  uint64_t seed_;
  double density_;
  std::unordered_map<uint64_t, std::vector<Scatterer>> tiles_;
};

}  // namespace rig::sim
