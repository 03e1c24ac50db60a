#include "sim_process.hpp"

#include "rig/core/unix_request.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "rig/core/spawn.hpp"

namespace rig::test {
namespace {

using Clock = std::chrono::steady_clock;

std::string drain(int fd) {
  std::string s;
  char buf[4096];
  while (true) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 0) <= 0) break;
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    s.append(buf, static_cast<std::size_t>(n));
  }
  return s;
}

}  // namespace

SimProcess::SimProcess(const std::string& config, uint64_t seed, std::vector<std::string> extra) {
  char tmpl[] = "/tmp/rig-sim-test.XXXXXX";
  if (!::mkdtemp(tmpl)) throw std::runtime_error("mkdtemp failed");
  dir_ = tmpl;
  std::vector<std::string> args = {RIG_BIN_DIR "/rig-sim", "--config",  config, "--seed",
                                   std::to_string(seed),   "--run-dir", dir_,   "--ephemeral-ports"};
  args.insert(args.end(), extra.begin(), extra.end());
  auto child = spawn(args, ChildStderr::kPipe);
  if (!child) throw std::runtime_error(child.error().message);
  pid_ = child->pid;
  out_fd_ = child->out;
  err_fd_ = child->err;
  std::string line;
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < deadline) {
    pollfd p{out_fd_, POLLIN, 0};
    const int ms =
        static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
    if (::poll(&p, 1, ms) <= 0) break;
    char c;
    if (::read(out_fd_, &c, 1) != 1) break;  // rig-sim exited
    if (c != '\n') {
      line += c;
      continue;
    }
    if (line.rfind("READY ", 0) == 0) {
      ready_ = nlohmann::json::parse(line.substr(6));
      return;
    }
    line.clear();
  }
  const std::string errs = drain(err_fd_);
  stop();
  throw std::runtime_error("rig-sim printed no READY line; stderr: " + errs);
}

int SimProcess::stop() {
  if (pid_ <= 0) return 0;
  ::kill(pid_, SIGTERM);
  int status = 0;
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  if (out_fd_ >= 0) ::close(out_fd_);
  if (err_fd_ >= 0) ::close(err_fd_);
  out_fd_ = err_fd_ = -1;
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

SimProcess::~SimProcess() {
  stop();
}

SerialClient::SerialClient(const std::string& path) {
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (fd_ < 0) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
  termios t{};
  ::tcgetattr(fd_, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(fd_, TCSANOW, &t);
  ::tcflush(fd_, TCIFLUSH);  // like a driver: drop whatever the device printed before we came
}

SerialClient::~SerialClient() {
  if (fd_ >= 0) ::close(fd_);
}

void SerialClient::write(const std::string& bytes) {
  std::size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + off, bytes.size() - off);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else {
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, 1000) <= 0) throw std::runtime_error("serial write timed out");
    }
  }
}

std::string SerialClient::read_until(const std::function<bool(const std::string&)>& done,
                                     std::chrono::milliseconds deadline) {
  std::string buf;
  const auto end = Clock::now() + deadline;
  char tmp[8192];
  while (!done(buf)) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
    if (left <= 0) break;
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r <= 0) break;
    if (p.revents & (POLLHUP | POLLERR)) {
      hung_up_ = true;
      break;
    }
    const ssize_t n = ::read(fd_, tmp, sizeof tmp);
    if (n > 0) buf.append(tmp, static_cast<std::size_t>(n));
    if (n < 0 && errno == EIO) {
      hung_up_ = true;
      break;
    }
  }
  return buf;
}

std::string SerialClient::read_line_with(const std::string& needle, std::chrono::milliseconds deadline) {
  return read_until(
      [&](const std::string& b) {
        const auto p = b.find(needle);
        return p != std::string::npos && b.find('\n', p) != std::string::npos;
      },
      deadline);
}

std::string SerialClient::read_for(std::chrono::milliseconds window) {
  return read_until([](const std::string&) { return false; }, window);
}

bool SerialClient::wait_hangup(std::chrono::milliseconds deadline) {
  read_until([this](const std::string&) { return hung_up_; }, deadline);
  return hung_up_;
}

nlohmann::json control(const std::string& path, const nlohmann::json& request) {
  auto reply = unix_line_request(path, request.dump());
  if (!reply) throw std::runtime_error(reply.error().message);
  return nlohmann::json::parse(*reply);
}

}  // namespace rig::test
