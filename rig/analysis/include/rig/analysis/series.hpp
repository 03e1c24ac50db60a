#pragma once
// Time series read from CSV files (ground truth, IMU), with linear interpolation.
// CSV: a header line with column names, then numeric rows; '#' lines are comments.
// Loading throws std::runtime_error naming the file, line and column. Immutable afterwards.

#include <iosfwd>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace rig::analysis {

class Series {
 public:
  Series() = default;
  Series(std::vector<double> t, std::vector<double> v);
  /// Linear interpolation; nullopt outside [front, back] or in a gap longer than max_gap.
  std::optional<double> at(double t, double max_gap = std::numeric_limits<double>::infinity()) const;
  /// ∫ v dt over [t0, t1] by the trapezoid rule on the samples (nullopt outside the data).
  std::optional<double> integral(double t0, double t1) const;
  bool empty() const { return t_.empty(); }
  std::size_t size() const { return t_.size(); }
  const std::vector<double>& t() const { return t_; }
  const std::vector<double>& v() const { return v_; }

 private:
  std::vector<double> t_, v_;
};

struct CsvTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> data;  ///< data[column][row]
  const std::vector<double>& column(const std::string& name, const std::string& origin) const;
  bool has(const std::string& name) const;
};
CsvTable read_csv(const std::string& path);
/// From any stream; `origin` names it in errors.
CsvTable read_csv(std::istream& in, const std::string& origin);

/// Series of `value_column` against `time_column` from a CSV file (rows must be time-ordered).
Series load_series(const std::string& path, const std::string& time_column, const std::string& value_column);
Series series_from(const CsvTable& t, const std::string& origin, const std::string& time_column,
                   const std::string& value_column);

}  // namespace rig::analysis
