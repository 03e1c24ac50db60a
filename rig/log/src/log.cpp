#include "rig/log/log.hpp"

#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <vector>

#include <spdlog/async.h>
#include <spdlog/sinks/rotating_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>

namespace rig::log {
namespace {

constexpr std::size_t kQueueSize = 8192;
constexpr std::size_t kFileBytes = 10u << 20, kFiles = 5;
constexpr const char* kConsolePattern = "%Y-%m-%d %H:%M:%S.%e %^%l%$ [%n] %v";
constexpr const char* kFilePattern = "%Y-%m-%d %H:%M:%S.%e %l [%n] %v";
constexpr const char* kJournalPattern = "[%n] %v";  // the journal keeps time and priority itself

struct Levels {
  spdlog::level::level_enum all = spdlog::level::info;
  std::map<std::string, spdlog::level::level_enum> by_name;
  spdlog::level::level_enum of(const std::string& name) const {
    auto it = by_name.find(name);
    return it == by_name.end() ? all : it->second;
  }
};

struct State {
  std::mutex m;
  std::vector<spdlog::sink_ptr> sinks;
  std::shared_ptr<spdlog::details::thread_pool> pool;
  Levels levels;
  std::string where = "stderr";
};
State& state() {
  static State s;
  return s;
}

Result<spdlog::level::level_enum> level_named(const std::string& s) {
  static const std::map<std::string, spdlog::level::level_enum> names = {
      {"trace", spdlog::level::trace}, {"debug", spdlog::level::debug},       {"info", spdlog::level::info},
      {"warn", spdlog::level::warn},   {"warning", spdlog::level::warn},      {"error", spdlog::level::err},
      {"err", spdlog::level::err},     {"critical", spdlog::level::critical}, {"off", spdlog::level::off}};
  auto it = names.find(s);
  if (it == names.end())
    return Error{Errc::kInvalidArgument,
                 "'" + s + "' is not a log level (trace, debug, info, warn, error, critical, off)"};
  return it->second;
}

bool known_logger(const std::string& n) {
  for (const char* k : kLoggers)
    if (n == k) return true;
  return false;
}

Result<Levels> parse_levels(const std::string& spec) {
  Levels out;
  std::size_t i = 0;
  while (i <= spec.size()) {
    const std::size_t j = std::min(spec.find(',', i), spec.size());
    const std::string part = spec.substr(i, j - i);
    i = j + 1;
    if (part.empty()) continue;
    const auto eq = part.find('=');
    const std::string name = eq == std::string::npos ? "" : part.substr(0, eq);
    auto lv = level_named(eq == std::string::npos ? part : part.substr(eq + 1));
    if (!lv) return Error{Errc::kInvalidArgument, "log level spec '" + spec + "': " + lv.error().message};
    if (name.empty()) {
      out.all = lv.value();
    } else if (!known_logger(name)) {
      std::string known;
      for (const char* k : kLoggers) known += std::string(known.empty() ? "" : ", ") + k;
      return Error{Errc::kInvalidArgument, "log level spec '" + spec + "': no logger '" + name + "' (" + known + ")"};
    } else {
      out.by_name[name] = lv.value();
    }
  }
  return out;
}

// Callers hold state().m.
std::shared_ptr<spdlog::logger> make_logger(State& s, const std::string& name) {
  std::shared_ptr<spdlog::logger> l;
  if (s.pool) {
    l = std::make_shared<spdlog::async_logger>(name, s.sinks.begin(), s.sinks.end(), s.pool,
                                               spdlog::async_overflow_policy::overrun_oldest);
  } else {
    if (s.sinks.empty()) s.sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
    l = std::make_shared<spdlog::logger>(name, s.sinks.begin(), s.sinks.end());
  }
  l->set_level(s.levels.of(name));
  l->flush_on(spdlog::level::warn);
  spdlog::register_logger(l);
  return l;
}

}  // namespace

Status check_levels(const std::string& spec) {
  auto l = parse_levels(spec);
  if (!l) return l.error();
  return ok_status();
}

bool stderr_is_journal() {
  const char* js = std::getenv("JOURNAL_STREAM");
  if (!js) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(js, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (::fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

Status setup(const Options& o) {
  const char* env = std::getenv("SPDLOG_LEVEL");
  auto lv = parse_levels(!o.levels.empty() ? o.levels : env ? env : "info");
  if (!lv) return lv.error();
  std::vector<spdlog::sink_ptr> sinks;
  const bool journal = o.target == Target::kJournal || (o.target == Target::kAuto && stderr_is_journal());
  std::string where = journal ? "journal" : "stderr";
  if (journal) {
    sinks.push_back(std::make_shared<spdlog::sinks::systemd_sink_mt>(o.ident, true));
    sinks.back()->set_pattern(kJournalPattern);
  } else {
    sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
    sinks.back()->set_pattern(kConsolePattern);
  }
  if (!o.file.empty()) {
    try {
      sinks.push_back(std::make_shared<spdlog::sinks::rotating_file_sink_mt>(o.file, kFileBytes, kFiles));
    } catch (const spdlog::spdlog_ex& e) {
      return Error{Errc::kInvalidArgument, "cannot open the log file " + o.file + ": " + e.what()};
    }
    sinks.back()->set_pattern(kFilePattern);
    where += ", file " + o.file;
  }
  State& s = state();
  std::lock_guard lk(s.m);
  spdlog::drop_all();
  s.sinks = std::move(sinks);
  s.levels = std::move(lv.value());
  s.where = where;
  s.pool = std::make_shared<spdlog::details::thread_pool>(kQueueSize, 1);
  for (const char* n : kLoggers) make_logger(s, n);
  // Lines below warn reach the file within a second, not only at the next warning (a watchdog
  // kill or crash loses at most that second).
  spdlog::flush_every(std::chrono::seconds(1));
  return ok_status();
}

std::shared_ptr<spdlog::logger> get(const std::string& name) {
  State& s = state();
  std::lock_guard lk(s.m);
  if (auto l = spdlog::get(name)) return l;
  return make_logger(s, name);
}

std::string describe() {
  State& s = state();
  std::lock_guard lk(s.m);
  return s.where;
}

std::size_t dropped() {
  State& s = state();
  std::lock_guard lk(s.m);
  return s.pool ? s.pool->overrun_counter() : 0;
}

void shutdown() {
  State& s = state();
  std::lock_guard lk(s.m);
  spdlog::shutdown();  // stops the periodic flush; each async logger flushes what it queued
  s.pool.reset();      // joins the logging thread once the last logger is gone
  s.sinks.clear();
}

std::string hex(std::string_view bytes, std::size_t max) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  const std::size_t n = std::min(bytes.size(), max);
  out.reserve(n * 3 + 24);
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out += ' ';
    const auto b = static_cast<unsigned char>(bytes[i]);
    out += kDigits[b >> 4];
    out += kDigits[b & 15];
  }
  if (bytes.size() > max) out += " … (" + std::to_string(bytes.size()) + " bytes)";
  return out;
}

void trace_bytes(spdlog::logger& logger, const char* dir, std::string_view bytes) {
  if (!logger.should_log(spdlog::level::trace)) return;
  logger.trace("{} {} B: {}", dir, bytes.size(), hex(bytes));
}

}  // namespace rig::log
