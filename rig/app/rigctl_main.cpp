// rigctl: the command line for rigd's control socket (until the REST API lands).
//   rigctl --socket PATH status | pause | resume | abort | estop | confirm NAME
//   rigctl ports
// Prints rigd's JSON reply. Exit status: 0 ok, 2 error (unreachable, refused, bad usage).
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "rig/transport/port_discovery.hpp"

int main(int argc, char** argv) {
  std::string socket = "build/demo/rigd.sock";
  std::vector<std::string> args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--socket" && i + 1 < argc) {
      socket = argv[++i];
    } else {
      args.push_back(a);
    }
  }
  if (args.empty()) {
    std::cerr << "usage: rigctl [--socket PATH] status|pause|resume|abort|estop|confirm NAME|ports\n";
    return 2;
  }
  if (args[0] == "ports") {
    for (const auto& p : rig::transport::list_ports()) {
      std::printf("%-20s %04x:%04x %-22s %s\n", p.path.c_str(), p.vid < 0 ? 0 : p.vid, p.pid < 0 ? 0 : p.pid,
                  p.serial.c_str(), p.description.c_str());
    }
    return 0;
  }
  nlohmann::json req = {{"cmd", args[0]}, {"who", std::getenv("USER") ? std::getenv("USER") : "rigctl"}};
  if (args[0] == "confirm") {
    if (args.size() < 2) {
      std::cerr << "rigctl: confirm needs the operator's name\n";
      return 2;
    }
    req["who"] = args[1];
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, socket.c_str(), sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    std::cerr << "rigctl: cannot reach rigd at " << socket << ": " << std::strerror(errno) << "\n";
    return 2;
  }
  const std::string line = req.dump() + "\n";
  if (::write(fd, line.data(), line.size()) != static_cast<ssize_t>(line.size())) return 2;
  std::string reply;
  char c;
  while (::read(fd, &c, 1) == 1 && c != '\n') reply += c;
  ::close(fd);
  const auto j = nlohmann::json::parse(reply, nullptr, false);
  if (j.is_discarded()) {
    std::cerr << "rigctl: unreadable reply: " << reply << "\n";
    return 2;
  }
  std::cout << j.dump(2) << "\n";
  return j.value("ok", false) ? 0 : 2;
}
