#include "sim/acoustics/scatter_field.hpp"

#include <cmath>

#include "sim/acoustics/rng.hpp"

namespace rig::sim {

const std::vector<Scatterer>& ScatterField::tile(int64_t ix, int64_t iy) {
  const uint64_t key = (static_cast<uint64_t>(ix) << 32) ^ static_cast<uint64_t>(iy & 0xffffffff);
  auto it = tiles_.find(key);
  if (it != tiles_.end()) return it->second;
  Rng rng(hash_seed(seed_, static_cast<uint64_t>(ix), static_cast<uint64_t>(iy)));
  const auto n = static_cast<std::size_t>(std::lround(density_ * kTile * kTile));
  std::vector<Scatterer> v;
  v.reserve(n);
  const double s = std::sqrt(0.5);
  for (std::size_t k = 0; k < n; ++k) {
    const double x = (static_cast<double>(ix) + rng.uniform()) * kTile;
    const double y = (static_cast<double>(iy) + rng.uniform()) * kTile;
    const double gr = rng.normal() * s, gi = rng.normal() * s;
    v.push_back({static_cast<float>(x), static_cast<float>(y), {static_cast<float>(gr), static_cast<float>(gi)}});
  }
  return tiles_.emplace(key, std::move(v)).first->second;
}

}  // namespace rig::sim
