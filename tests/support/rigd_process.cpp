#include "rigd_process.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <stdexcept>

#include "rig/http/client.hpp"

namespace rig::test {

Rigd::Rigd(std::vector<std::string> args) {
  std::vector<std::string> argv = {RIG_BIN_DIR "/rigd", "--bench", RIG_SOURCE_DIR "/fixtures/bench-sim.json", "--http",
                                   "127.0.0.1:0"};
  argv.insert(argv.end(), args.begin(), args.end());
  proc_ = std::make_unique<ChildProcess>(argv);
  const std::string tag = "listening on http://127.0.0.1:";
  if (!proc_->read_until(tag, 30)) throw std::runtime_error("rigd did not start its API:\n" + proc_->text());
  proc_->read_until("/ (web page", 5);
  port_ = std::stoi(proc_->text().substr(proc_->text().find(tag) + tag.size()));
}

std::string Rigd::sim_control() const {
  const auto& t = proc_->text();
  const auto p = t.find("control ");
  if (p == std::string::npos) return "";
  return t.substr(p + 8, t.find(')', p) - p - 8);
}

ApiReply Rigd::api(const std::string& method, const std::string& target, const nlohmann::json& body, bool auth) const {
  http::Url u;
  u.port = static_cast<uint16_t>(port_);
  std::vector<std::string> h;
  if (auth) h.push_back("Authorization: Bearer " + kSimToken);
  auto r = http::request(u, method, target, body.is_null() ? "" : body.dump(), h, 30);
  ApiReply out;
  if (!r) {
    out.raw = r.error().message;
    return out;
  }
  out.status = r->status;
  out.raw = r->body;
  out.headers = r->headers;
  out.body = nlohmann::json::parse(r->body, nullptr, false);
  if (out.body.is_discarded()) out.body = r->body;
  return out;
}

bool Rigd::wait_event(const std::string& kind, const std::function<bool(const nlohmann::json&)>& pred,
                      double deadline_s) const {
  http::Url u;
  u.port = static_cast<uint16_t>(port_);
  bool found = false;
  auto r = http::stream_events(
      u, "/api/v1/events?after=0", {},
      [&](const std::string& ev, const std::string& data) {
        if (ev != kind) return true;
        const auto j = nlohmann::json::parse(data, nullptr, false);
        found = !j.is_discarded() && pred(j["data"]);
        return !found;
      },
      deadline_s);
  return r && found;
}

std::pair<int, std::string> Rigd::rigctl(const std::string& args) const {
  const std::string cmd =
      std::string(RIG_BIN_DIR) + "/rigctl --url " + url() + " --token " + kSimToken + " " + args + " 2>&1";
  std::string out;
  FILE* f = ::popen(cmd.c_str(), "r");
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) out += buf;
  const int st = ::pclose(f);
  return {WEXITSTATUS(st), out};
}

std::string temp_db() {
  char t[] = "/tmp/rigd-test-XXXXXX";
  if (!::mkdtemp(t)) throw std::runtime_error("mkdtemp failed");
  return std::string(t) + "/batrig.sqlite";
}

}  // namespace rig::test
