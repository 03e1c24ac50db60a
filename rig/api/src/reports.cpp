#include "rig/api/reports.hpp"

#include <fstream>

#include <boost/asio/post.hpp>

#include "html_report.hpp"
#include "junit.hpp"
#include "rig/api/queries.hpp"

namespace rig::api {
namespace fs = std::filesystem;

namespace {

void write_file(const fs::path& path, const std::string& text) {
  const fs::path part = path.string() + ".part";
  {
    std::ofstream f(part, std::ios::binary | std::ios::trunc);
    f << text;
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + part.string());
  }
  fs::rename(part, path);
}

nlohmann::json counts(const nlohmann::json& run) {
  nlohmann::json c = {{"points", 0}, {"done", 0}, {"failed", 0}, {"invalid", 0}};
  for (const auto& p : run.value("points", nlohmann::json::array())) {
    c["points"] = c["points"].get<int>() + 1;
    const std::string st = p.value("status", "");
    if (c.contains(st)) c[st] = c[st].get<int>() + 1;
  }
  return c;
}

}  // namespace

nlohmann::json write_run_reports(storage::Db& db, int64_t run, const fs::path& dir) {
  try {
    const nlohmann::json r = get_run(db, run);
    const fs::path out = dir / ("run-" + std::to_string(run));
    fs::create_directories(out);
    write_file(out / "junit.xml", junit_report(r));
    write_file(out / "report.html", html_report(db, run));
    return {{"outcome", r.value("outcome", nlohmann::json())},
            {"status", r.value("status", "")},
            {"counts", counts(r)},
            {"summary", r.value("summary", nlohmann::json::object())},
            {"reports", {{"junit", (out / "junit.xml").string()}, {"html", (out / "report.html").string()}}}};
  } catch (const std::exception& e) {
    return {{"error", "reports of run " + std::to_string(run) + " in " + dir.string() + ": " + e.what()}};
  }
}

void write_run_reports(boost::asio::io_context& io, storage::ReaderPool& readers, int64_t run, const fs::path& dir,
                       std::function<void(nlohmann::json)> done) {
  const bool queued = readers.post([&io, run, dir, done](storage::Db& db) {
    auto r = write_run_reports(db, run, dir);
    boost::asio::post(io, [done, r = std::move(r)] { done(r); });
  });
  if (!queued) done({{"error", "reports of run " + std::to_string(run) + ": the reader queue is full"}});
}

}  // namespace rig::api
