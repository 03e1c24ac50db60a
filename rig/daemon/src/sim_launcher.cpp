#include "rig/daemon/sim_launcher.hpp"

#include "rig/core/unix_request.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <thread>
#include <vector>

#include "rig/core/spawn.hpp"

namespace rig::daemon {

SimLauncher::~SimLauncher() {
  if (pid_ > 0) {
    ::kill(pid_, SIGTERM);
    ::waitpid(pid_, nullptr, 0);
  }
  if (out_ >= 0) ::close(out_);
}

Status SimLauncher::start(const std::string& binary, const std::string& config, uint64_t seed, const std::string& dir,
                          const SchedRequest& sched) {
  // Free UDP ports: several simulated benches (parallel tests, two technicians) can run at once;
  // rigd takes the endpoints from READY anyway.
  std::vector<std::string> args = {
      binary, "--config",          config,    "--seed",         std::to_string(seed), "--run-dir",
      dir,    "--ephemeral-ports", "--sched", sched.to_string()};
  // The simulated rig does not outlive rigd, even after kill -9.
  auto child = spawn(args, ChildStderr::kInherit, true);
  if (!child) return child.error();
  pid_ = child->pid;
  out_ = child->out;
  std::string line;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < end) {
    pollfd f{out_, POLLIN, 0};
    if (::poll(&f, 1, 200) <= 0) continue;
    char c;
    if (::read(out_, &c, 1) != 1) break;
    if (c != '\n') {
      line += c;
      continue;
    }
    if (line.rfind("READY ", 0) == 0) {
      ready_ = nlohmann::json::parse(line.substr(6));
      // From here on rig-sim's stdout goes to our stderr. Nobody reading the pipe would let it
      // fill and block the simulator, or (once closed) kill it with SIGPIPE at its next line.
      // The thread owns the descriptor and ends at rig-sim's EOF.
      std::thread([fd = std::exchange(out_, -1)] {
        char b[4096];
        ssize_t n;
        while ((n = ::read(fd, b, sizeof b)) > 0) {
          if (::write(2, b, static_cast<std::size_t>(n)) < 0) break;
        }
        ::close(fd);
      }).detach();
      return ok_status();
    }
    line.clear();
  }
  return Error{Errc::kPermanent, "rig-sim (" + binary + ") printed no READY line; see its stderr"};
}

Status SimLauncher::attach(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error{Errc::kPermanent, "cannot open " + path};
  ready_ = nlohmann::json::parse(in, nullptr, false);
  if (ready_.is_discarded() || !ready_.is_object())
    return Error{Errc::kPermanent, path + " is not a rig-sim ready.json"};
  pid_ = -1;  // not ours to stop
  return ok_status();
}

Result<std::string> SimLauncher::resolve(const std::string& spec) const {
  if (spec.rfind("sim:", 0) != 0) return spec;
  const std::string key = spec.substr(4);
  if (!ready_.contains(key)) return Error{Errc::kPermanent, "rig-sim's READY has no endpoint '" + key + "'"};
  return ready_[key].is_string() ? ready_[key].get<std::string>() : ready_[key].dump();
}

Result<nlohmann::json> sim_query(const std::string& path, const nlohmann::json& request) {
  auto reply = unix_line_request(path, request.dump());
  if (!reply) return Error{reply.error().code, "rig-sim control: " + reply.error().message};
  auto j = nlohmann::json::parse(*reply, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.value("ok", false)) {
    return Error{Errc::kRejected,
                 "rig-sim control: " + (j.is_discarded() || !j.is_object() ? *reply : j.value("error", *reply))};
  }
  return j;
}

Status sim_control(const std::string& path, const nlohmann::json& request) {
  auto r = sim_query(path, request);
  if (!r) return Error{r.error().code, "simulated operator: " + r.error().message};
  return ok_status();
}

}  // namespace rig::daemon
