#include "rig/analysis/series.hpp"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <stdexcept>

namespace rig::analysis {

Series::Series(std::vector<double> t, std::vector<double> v) : t_(std::move(t)), v_(std::move(v)) {
  if (t_.size() != v_.size()) throw std::invalid_argument("series: time and value sizes differ");
}

std::optional<double> Series::at(double t, double max_gap) const {
  if (t_.empty() || t < t_.front() || t > t_.back()) return std::nullopt;
  auto it = std::upper_bound(t_.begin(), t_.end(), t);
  if (it == t_.end()) return v_.back();
  const auto i = static_cast<std::size_t>(it - t_.begin());
  if (i == 0) return v_.front();
  const double t0 = t_[i - 1], t1 = t_[i];
  if (t1 - t0 > max_gap) return std::nullopt;
  const double u = t1 > t0 ? (t - t0) / (t1 - t0) : 0.0;
  return v_[i - 1] + u * (v_[i] - v_[i - 1]);
}

std::optional<double> Series::integral(double a, double b) const {
  if (b < a) return std::nullopt;
  auto va = at(a), vb = at(b);
  if (!va || !vb) return std::nullopt;
  auto i = static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), a) - t_.begin());
  double acc = 0, tp = a, vp = *va;
  for (; i < t_.size() && t_[i] < b; ++i) {
    acc += 0.5 * (vp + v_[i]) * (t_[i] - tp);
    tp = t_[i];
    vp = v_[i];
  }
  acc += 0.5 * (vp + *vb) * (b - tp);
  return acc;
}

bool CsvTable::has(const std::string& name) const {
  return std::find(columns.begin(), columns.end(), name) != columns.end();
}

const std::vector<double>& CsvTable::column(const std::string& name, const std::string& origin) const {
  auto it = std::find(columns.begin(), columns.end(), name);
  if (it == columns.end()) {
    std::string have;
    for (const auto& c : columns) have += (have.empty() ? "" : ", ") + c;
    throw std::runtime_error(origin + ": no column '" + name + "' (columns: " + have + ")");
  }
  return data[static_cast<std::size_t>(it - columns.begin())];
}

CsvTable read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  return read_csv(in, path);
}

CsvTable read_csv(std::istream& in, const std::string& path) {
  CsvTable t;
  std::string line;
  std::size_t lineno = 0;
  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::size_t pos = 0;
    while (true) {
      auto c = s.find(',', pos);
      std::string f = s.substr(pos, c == std::string::npos ? c : c - pos);
      while (!f.empty() && (f.back() == '\r' || f.back() == ' ')) f.pop_back();
      while (!f.empty() && f.front() == ' ') f.erase(f.begin());
      out.push_back(f);
      if (c == std::string::npos) break;
      pos = c + 1;
    }
    return out;
  };
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#' || line == "\r") continue;
    auto f = split(line);
    if (t.columns.empty()) {
      t.columns = f;
      t.data.resize(f.size());
      continue;
    }
    if (f.size() != t.columns.size()) {
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": " + std::to_string(f.size()) +
                               " fields, header has " + std::to_string(t.columns.size()));
    }
    for (std::size_t k = 0; k < f.size(); ++k) {
      double v = 0;
      auto [p, ec] = std::from_chars(f[k].data(), f[k].data() + f[k].size(), v);
      if (ec != std::errc() || p != f[k].data() + f[k].size()) {
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": column '" + t.columns[k] +
                                 "' is not a number: '" + f[k] + "'");
      }
      t.data[k].push_back(v);
    }
  }
  if (t.columns.empty()) throw std::runtime_error(path + ": empty file (no header line)");
  return t;
}

Series load_series(const std::string& path, const std::string& tc, const std::string& vc) {
  return series_from(read_csv(path), path, tc, vc);
}

Series series_from(const CsvTable& t, const std::string& path, const std::string& tc, const std::string& vc) {
  const auto& tt = t.column(tc, path);
  for (std::size_t i = 1; i < tt.size(); ++i) {
    if (tt[i] < tt[i - 1]) {
      throw std::runtime_error(path + ": column '" + tc + "' is not time-ordered at row " + std::to_string(i + 1));
    }
  }
  return Series(tt, t.column(vc, path));
}

}  // namespace rig::analysis
