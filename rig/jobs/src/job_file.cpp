#include "rig/jobs/job_file.hpp"

#include <cctype>
#include <stdexcept>

#include "protocols/json_fields.hpp"

namespace rig::jobs {
namespace {

bool good_name(const std::string& n) {
  if (n.empty() || n.size() > 64) return false;
  for (const char c : n)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') return false;
  return true;
}

}  // namespace

Job job_from_json(const nlohmann::json& j, const std::string& origin) {
  const protocols::JsonReader r(j, origin);
  r.only({"name", "sweep", "when", "time_zone", "window_h", "priority", "tags", "notify", "baseline", "enabled",
          "description"});
  Job job;
  job.spec.name = r.string("name");
  if (!good_name(job.spec.name)) r.fail("name", "must be 1 to 64 letters, digits, '-', '_' or '.'");
  job.sweep = r.string("sweep");
  job.description = r.string("description", "");
  if (job.sweep.empty() || job.sweep.find('/') != std::string::npos)
    r.fail("sweep", "must name a file in the bench's sweeps/ directory");
  const std::string when = r.string("when");
  if (when != "now") {
    auto c = Cron::parse(when);
    if (!c) r.fail("when", "is not \"now\" or a cron expression: " + c.error().message);
    job.spec.when = c.value();
  }
  job.spec.time_zone = r.string("time_zone", "UTC");
  if (auto tz = check_time_zone(job.spec.time_zone); !tz) r.fail("time_zone", tz.error().message);
  job.spec.window = std::chrono::seconds(static_cast<int64_t>(r.number("window_h", 6, 0, 168) * 3600));
  job.spec.priority = static_cast<int>(r.number("priority", 0, -100, 100));
  job.spec.enabled = r.boolean("enabled", true);
  if (r.has("tags")) job.tags = r.strings("tags");
  if (r.has("notify")) {
    const auto& n = r.raw().at("notify");
    if (!n.is_array()) r.fail("notify", "must be an array of {\"webhook\": URL}");
    for (std::size_t i = 0; i < n.size(); ++i) {
      const protocols::JsonReader t(n[i], origin, "notify[" + std::to_string(i) + "]");
      t.only({"webhook"});
      const std::string url = t.string("webhook");
      if (url.rfind("http://", 0) != 0 && url.rfind("https://", 0) != 0) t.fail("webhook", "must be an http(s) URL");
      job.webhooks.push_back(url);
    }
  }
  if (auto b = r.object("baseline")) {
    b->only({"run", "first"});
    if (b->has("run") == b->has("first")) r.fail("baseline", "must be {\"run\": ID} or {\"first\": true}");
    if (b->has("run")) job.baseline_run = static_cast<int64_t>(b->number("run", 1, 9.0e15));
    if (b->has("first") && !b->boolean("first", false)) r.fail("baseline", "\"first\" can only be true");
    job.baseline_first = b->has("first");
  }
  return job;
}

Job load_job(const std::string& path) {
  return job_from_json(protocols::read_json_file(path), path);
}

nlohmann::json Job::to_json() const {
  nlohmann::json j = {{"name", spec.name},
                      {"sweep", sweep},
                      {"description", description},
                      {"when", spec.when ? spec.when->text() : "now"},
                      {"time_zone", spec.time_zone},
                      {"window_h", static_cast<double>(spec.window.count()) / 3600},
                      {"priority", spec.priority},
                      {"enabled", spec.enabled},
                      {"tags", tags},
                      {"notify", nlohmann::json::array()}};
  for (const auto& w : webhooks) j["notify"].push_back({{"webhook", w}});
  if (baseline_run) j["baseline"] = {{"run", *baseline_run}};
  if (baseline_first) j["baseline"] = {{"first", true}};
  return j;
}

}  // namespace rig::jobs
