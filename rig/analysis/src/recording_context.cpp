#include "rig/analysis/recording_context.hpp"

#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace rig::analysis {
namespace {

using nlohmann::json;

json fit_json(const timesync::ClockFit& f) {
  return {{"offset_s", f.offset_s},
          {"drift", f.drift},
          {"residual_rms_s", f.residual_rms_s},
          {"residual_max_s", f.residual_max_s},
          {"n", f.n},
          {"used", f.used},
          {"poor", f.poor}};
}

json header_json(const protocols::RsHeader& h) {
  json sensors = json::array();
  for (const auto& s : h.sensors)
    sensors.push_back({{"id", s.id},
                       {"fop_hz", s.fop_hz},
                       {"nb_samples", s.nb_samples},
                       {"first_skipped", s.first_skipped},
                       {"range_cm", s.range_cm}});
  return {{"dialect", h.dialect == protocols::RsDialect::kTdk ? "tdk" : "chirp"},
          {"sample_rate_sps", h.sample_rate_sps ? json(*h.sample_rate_sps) : json()},
          {"decimation", h.decimation},
          {"content", h.content == protocols::RsContent::kIq ? "iq" : "amp"},
          {"sensors", sensors}};
}

// Field access that names what is wrong (the stored JSON may be hand-edited or from a bug).
const json& field(const json& j, const char* name, const std::string& where) {
  if (!j.is_object() || !j.contains(name)) throw std::invalid_argument(where + ": missing '" + name + "'");
  return j.at(name);
}

template <class T>
T get(const json& j, const char* name, const std::string& where) {
  const json& v = field(j, name, where);
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    // nlohmann converts any number to an integer type by a cast (undefined beyond its range).
    // std::in_range compares across signedness (a size_t's max as int64 would be -1).
    const bool fits = v.is_number_integer() && (v.is_number_unsigned() ? std::in_range<T>(v.get<uint64_t>())
                                                                       : std::in_range<T>(v.get<int64_t>()));
    if (!fits)
      throw std::invalid_argument(where + ": '" + name + "' must be a whole number in range (" + v.dump() + ")");
  }
  try {
    return v.get<T>();
  } catch (const json::exception&) {
    throw std::invalid_argument(where + ": '" + name + "' has the wrong type (" + v.dump() + ")");
  }
}

timesync::ClockFit fit_from(const json& j, const std::string& where) {
  timesync::ClockFit f;
  f.offset_s = get<double>(j, "offset_s", where);
  f.drift = get<double>(j, "drift", where);
  f.residual_rms_s = get<double>(j, "residual_rms_s", where);
  f.residual_max_s = get<double>(j, "residual_max_s", where);
  f.n = get<std::size_t>(j, "n", where);
  f.used = get<std::size_t>(j, "used", where);
  f.poor = get<bool>(j, "poor", where);
  return f;
}

protocols::RsHeader header_from(const json& j) {
  const std::string w = "recording context header";
  protocols::RsHeader h;
  h.dialect = get<std::string>(j, "dialect", w) == "chirp" ? protocols::RsDialect::kChirp : protocols::RsDialect::kTdk;
  if (!field(j, "sample_rate_sps", w).is_null()) h.sample_rate_sps = get<double>(j, "sample_rate_sps", w);
  h.decimation = get<int>(j, "decimation", w);
  h.content = get<std::string>(j, "content", w) == "amp" ? protocols::RsContent::kAmp : protocols::RsContent::kIq;
  for (const auto& s : field(j, "sensors", w)) {
    protocols::RsSensorInfo si;
    si.id = get<int>(s, "id", w + " sensor");
    si.fop_hz = get<uint32_t>(s, "fop_hz", w + " sensor");
    si.nb_samples = get<int>(s, "nb_samples", w + " sensor");
    si.first_skipped = get<int>(s, "first_skipped", w + " sensor");
    si.range_cm = get<std::vector<double>>(s, "range_cm", w + " sensor");
    h.sensors.push_back(std::move(si));
  }
  return h;
}

}  // namespace

json recording_context(const PointRecording& r, const sweep::KitBench& kit) {
  return {{"height_m", r.height_m},
          {"temperature_c", r.temperature_c},
          {"humidity_pct", r.humidity_pct},
          {"host_static_end", r.host_static_end},
          {"kit_ready_s", r.kit_ready_s},
          {"header", header_json(r.header)},
          {"clocks",
           {{"evalkit", fit_json(r.kit_clock)},
            {"natnet", fit_json(r.mocap_clock)},
            {"crazyflie", fit_json(r.drone_clock)}}},
          {"kit",
           {{"sensor_a", kit.sensor_a},
            {"sensor_b", kit.sensor_b},
            {"baseline_m", kit.baseline_m},
            {"phase_sign", kit.phase_sign}}}};
}

sweep::KitBench recording_from_context(const json& j, PointRecording& r) {
  const std::string w = "recording context";
  r.height_m = get<double>(j, "height_m", w);
  r.temperature_c = get<double>(j, "temperature_c", w);
  r.humidity_pct = get<double>(j, "humidity_pct", w);
  r.host_static_end = get<double>(j, "host_static_end", w);
  r.kit_ready_s = get<double>(j, "kit_ready_s", w);
  r.header = header_from(field(j, "header", w));
  const json& c = field(j, "clocks", w);
  r.kit_clock = fit_from(field(c, "evalkit", w), w + " clock evalkit");
  r.mocap_clock = fit_from(field(c, "natnet", w), w + " clock natnet");
  r.drone_clock = fit_from(field(c, "crazyflie", w), w + " clock crazyflie");
  const json& k = field(j, "kit", w);
  sweep::KitBench kit;
  kit.sensor_a = get<int>(k, "sensor_a", w + " kit");
  kit.sensor_b = get<int>(k, "sensor_b", w + " kit");
  kit.baseline_m = get<double>(k, "baseline_m", w + " kit");
  kit.phase_sign = get<double>(k, "phase_sign", w + " kit");
  return kit;
}

}  // namespace rig::analysis
