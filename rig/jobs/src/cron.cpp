#include "rig/jobs/cron.hpp"

#include <array>
#include <cctype>
#include <charconv>
#include <chrono>
#include <vector>

namespace rig::jobs {
namespace {

namespace chr = std::chrono;

constexpr std::array<const char*, 12> kMonths = {"jan", "feb", "mar", "apr", "may", "jun",
                                                 "jul", "aug", "sep", "oct", "nov", "dec"};
constexpr std::array<const char*, 7> kDays = {"sun", "mon", "tue", "wed", "thu", "fri", "sat"};

struct Field {
  const char* name;
  int lo, hi;
  const char* const* names = nullptr;  // names[i] stands for first_name + i
  int names_n = 0, first_name = 0;
};

constexpr Field kMinute{"minute", 0, 59};
constexpr Field kHour{"hour", 0, 23};
constexpr Field kDom{"day of month", 1, 31};
constexpr Field kMonth{"month", 1, 12, kMonths.data(), 12, 1};
constexpr Field kDow{"day of week", 0, 7, kDays.data(), 7, 0};  // 7 is Sunday too

Error bad(const Field& f, std::string_view token, const std::string& why) {
  return Error{Errc::kInvalidArgument, std::string("cron ") + f.name + " field: '" + std::string(token) + "' " + why};
}

/// A number or (for months and weekdays) a name.
Result<int> value(const Field& f, std::string_view s, std::string_view token) {
  int v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec == std::errc() && r.ptr == s.data() + s.size()) {
    if (v < f.lo || v > f.hi)
      return bad(f, token, "is out of range " + std::to_string(f.lo) + "-" + std::to_string(f.hi));
    return v;
  }
  std::string lower(s);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (int i = 0; i < f.names_n; ++i)
    if (lower == f.names[i]) return f.first_name + i;
  return bad(f, token, f.names ? "is not a number or a name" : "is not a number");
}

/// One comma-separated part: *, a, a-b, each optionally /step; sets its values in `out`.
Status part(const Field& f, std::string_view p, std::vector<bool>& out) {
  int step = 1;
  std::string_view range = p;
  if (const auto slash = p.find('/'); slash != std::string_view::npos) {
    range = p.substr(0, slash);
    const std::string_view st = p.substr(slash + 1);
    const auto r = std::from_chars(st.data(), st.data() + st.size(), step);
    if (r.ec != std::errc() || r.ptr != st.data() + st.size() || step < 1)
      return bad(f, p, "has a step that is not a whole number of at least 1");
  }
  int a = f.lo, b = f.hi;
  if (range != "*") {
    const auto dash = range.find('-');
    auto va = value(f, range.substr(0, dash), p);
    if (!va) return va.error();
    a = b = va.value();
    if (dash != std::string_view::npos) {
      auto vb = value(f, range.substr(dash + 1), p);
      if (!vb) return vb.error();
      b = vb.value();
      if (b < a) return bad(f, p, "is a range that runs backwards");
    } else if (p.find('/') != std::string_view::npos) {
      b = f.hi;  // "5/15": from 5 to the end, every 15 (as cronie reads it)
    }
  }
  for (int v = a; v <= b; v += step) out[static_cast<std::size_t>(v - f.lo)] = true;
  return ok_status();
}

template <std::size_t N>
Status field(const Field& f, std::string_view text, std::bitset<N>& bits) {
  std::vector<bool> on(static_cast<std::size_t>(f.hi - f.lo + 1));
  std::size_t i = 0;
  while (i <= text.size()) {
    const std::size_t j = std::min(text.find(',', i), text.size());
    const std::string_view p = text.substr(i, j - i);
    if (p.empty()) return bad(f, text, "has an empty list item");
    if (auto s = part(f, p, on); !s) return s;
    i = j + 1;
  }
  for (std::size_t k = 0; k < on.size(); ++k)
    if (on[k]) bits.set((k + static_cast<std::size_t>(f.lo)) % N);  // % N: weekday 7 is 0
  return ok_status();
}

std::string_view shorthand(std::string_view s) {
  if (s == "@yearly" || s == "@annually") return "0 0 1 1 *";
  if (s == "@monthly") return "0 0 1 * *";
  if (s == "@weekly") return "0 0 * * 0";
  if (s == "@daily" || s == "@midnight") return "0 0 * * *";
  if (s == "@hourly") return "0 * * * *";
  return "";
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    const std::size_t j = i;
    while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    if (i > j) out.push_back(s.substr(j, i - j));
  }
  return out;
}

chr::sys_days days_of(int y, int m, int d) {
  return chr::sys_days(chr::year{y} / chr::month{static_cast<unsigned>(m)} / chr::day{static_cast<unsigned>(d)});
}

}  // namespace

Result<Cron> Cron::parse(std::string_view expr) {
  Cron c;
  c.text_ = std::string(trim(expr));
  std::string_view body = c.text_;
  if (!body.empty() && body[0] == '@') {
    body = shorthand(body);
    if (body.empty())
      return Error{Errc::kInvalidArgument, "cron: unknown shorthand '" + c.text_ +
                                               "' (@yearly, @annually, @monthly, @weekly, @daily, @midnight, @hourly)"};
  }
  const auto w = words(body);
  if (w.size() != 5)
    return Error{Errc::kInvalidArgument, "cron: '" + c.text_ + "' has " + std::to_string(w.size()) +
                                             " fields, needs 5 (minute hour day-of-month month day-of-week)"};
  if (auto s = field(kMinute, w[0], c.minute_); !s) return s.error();
  if (auto s = field(kHour, w[1], c.hour_); !s) return s.error();
  if (auto s = field(kDom, w[2], c.dom_); !s) return s.error();
  if (auto s = field(kMonth, w[3], c.month_); !s) return s.error();
  if (auto s = field(kDow, w[4], c.dow_); !s) return s.error();
  c.hour_any_ = w[1][0] == '*';
  c.dom_any_ = w[2][0] == '*';
  c.dow_any_ = w[4][0] == '*';
  return c;
}

bool Cron::day_matches(int year, int month, int day) const {
  if (!month_[static_cast<std::size_t>(month)]) return false;
  const bool dom = dom_[static_cast<std::size_t>(day)];
  const bool dow = dow_[chr::weekday(days_of(year, month, day)).c_encoding()];
  if (dom_any_ || dow_any_) return dom && dow;  // a "*" field matches every day anyway
  return dom || dow;
}

bool Cron::matches(const CivilMinute& t) const {
  return minute_[static_cast<std::size_t>(t.minute)] && hour_[static_cast<std::size_t>(t.hour)] &&
         day_matches(t.year, t.month, t.day);
}

std::optional<CivilMinute> Cron::next_after(const CivilMinute& t) const {
  // The minute after t, as civil arithmetic (no time zone: every day has 24 h here).
  const auto start = days_of(t.year, t.month, t.day) + chr::hours(t.hour) + chr::minutes(t.minute + 1);
  const auto first_day = chr::floor<chr::days>(start);
  const auto first_min = chr::duration_cast<chr::minutes>(start - first_day).count();
  for (int d = 0; d < 8 * 366 + 1; ++d) {
    const chr::year_month_day ymd(first_day + chr::days(d));
    const int y = static_cast<int>(ymd.year()), m = static_cast<int>(static_cast<unsigned>(ymd.month())),
              dd = static_cast<int>(static_cast<unsigned>(ymd.day()));
    if (!day_matches(y, m, dd)) continue;
    const int from = d == 0 ? static_cast<int>(first_min) : 0;
    for (int h = from / 60; h < 24; ++h) {
      if (!hour_[static_cast<std::size_t>(h)]) continue;
      for (int mi = h == from / 60 ? from % 60 : 0; mi < 60; ++mi)
        if (minute_[static_cast<std::size_t>(mi)]) return CivilMinute{y, m, dd, h, mi};
    }
  }
  return std::nullopt;
}

}  // namespace rig::jobs
