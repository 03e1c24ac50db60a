// Grbl's `$n` settings: which exist, how `$$` prints them, and what a mismatch says
// (grbl-notes.md §6; names after doc/markdown/settings.md).
#include <cmath>

#include "protocols/grbl.hpp"

namespace rig::protocols::grbl {

bool is_setting(int n) {
  switch (n) {
    case 0:
    case 1:
    case 2:
    case 3:
    case 4:
    case 5:
    case 6:
    case 10:
    case 11:
    case 12:
    case 13:
    case 20:
    case 21:
    case 22:
    case 23:
    case 24:
    case 25:
    case 26:
    case 27:
    case 30:
    case 31:
    case 32:
      return true;
    default:
      return n >= 100 && n < 140 && n % 10 < 3;
  }
}

bool is_integer_setting(int n) {
  return n <= 6 || n == 10 || n == 13 || (n >= 20 && n <= 23) || n == 26 || n == 32;
}

int setting_decimals(int n) {
  return is_integer_setting(n) || n == 30 || n == 31 ? 0 : 3;  // RPM: floats printed whole
}

std::string setting_text(int n) {
  static const char* const kAxis[] = {"X", "Y", "Z"};
  if (n >= 100 && n < 140 && n % 10 < 3) {
    const std::string axis = kAxis[n % 10];
    switch (n / 10 * 10) {
      case setting::kStepsPerMm:
        return axis + " steps/mm";
      case setting::kMaxRate:
        return axis + " max rate (mm/min)";
      case setting::kAccel:
        return axis + " acceleration (mm/s^2)";
      default:
        return axis + " max travel (mm)";
    }
  }
  switch (n) {
    case 0:
      return "step pulse (us)";
    case 1:
      return "step idle delay (ms)";
    case 2:
      return "step port invert mask";
    case 3:
      return "direction port invert mask";
    case 4:
      return "step enable invert";
    case 5:
      return "limit pins invert";
    case 6:
      return "probe pin invert";
    case setting::kStatusMask:
      return "status report mask";
    case 11:
      return "junction deviation (mm)";
    case 12:
      return "arc tolerance (mm)";
    case 13:
      return "report inches";
    case setting::kSoftLimits:
      return "soft limits";
    case setting::kHardLimits:
      return "hard limits";
    case setting::kHoming:
      return "homing cycle";
    case 23:
      return "homing direction invert mask";
    case 24:
      return "homing locate feed (mm/min)";
    case 25:
      return "homing search seek (mm/min)";
    case 26:
      return "homing switch debounce (ms)";
    case 27:
      return "homing switch pull-off (mm)";
    case 30:
      return "max spindle speed (RPM)";
    case 31:
      return "min spindle speed (RPM)";
    case 32:
      return "laser mode";
    default:
      return "";
  }
}

std::string format_setting(int n, double v) {
  return "$" + std::to_string(n) + "=" + format_number(v, setting_decimals(n));
}

std::vector<SettingMismatch> compare_settings(const Settings& have, const Settings& want) {
  std::vector<SettingMismatch> out;
  for (const auto& [n, w] : want) {
    const auto it = have.find(n);
    const double tolerance = 0.5 * std::pow(10.0, -setting_decimals(n));
    if (it == have.end()) {
      out.push_back({n, std::nullopt, w});
    } else if (!(std::fabs(it->second - w) < tolerance)) {
      out.push_back({n, it->second, w});
    }
  }
  return out;
}

std::string describe(const SettingMismatch& m) {
  const int d = setting_decimals(m.number);
  const std::string what = setting_text(m.number);
  std::string s = m.have ? format_setting(m.number, *m.have) : "$" + std::to_string(m.number) + " missing";
  return s + " (" + (what.empty() ? "" : what + "; ") + "wanted " + format_number(m.want, d) + ")";
}

}  // namespace rig::protocols::grbl
