// rig-sim under full load: the eval kit streaming pulse pairs at the physical limit (binary,
// 80-sample window), NatNet at 360 Hz, Crazyflie log blocks at 100 Hz, the stand moving back and
// forth with 5 Hz status polls. Measures rig-sim's CPU (utime + stime from /proc over the window,
// as % of one core) and resident memory, on the table and on the carpet. Target (issue 3):
// < 30 % of one core and < 100 MB. Prints measured figures only.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "proc_stats.hpp"
#include "sim_process.hpp"

namespace {

using Clock = std::chrono::steady_clock;

int open_pty(const std::string& p) {
  const int fd = ::open(p.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
  termios t{};
  ::tcgetattr(fd, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(fd, TCSANOW, &t);
  return fd;
}
// `connected`: only the peer's datagrams are accepted (CRTP replies come from its port). NatNet
// frames come from the data port, so its client socket stays unconnected, as Motive clients' do.
int udp_to(const std::string& hostport, bool connected, sockaddr_in* peer = nullptr) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<uint16_t>(std::stoi(hostport.substr(hostport.find(':') + 1))));
  if (connected) ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  if (peer) *peer = a;
  return fd;
}
void put(int fd, const std::string& s) {
  (void)!::write(fd, s.data(), s.size());
}

double cpu_seconds(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(f)), {});
  std::istringstream in(s.substr(s.rfind(')') + 2));
  std::string x;
  long ut = 0, st = 0;
  for (int i = 3; i <= 15; ++i) {
    in >> x;
    if (i == 14) ut = std::stol(x);
    if (i == 15) st = std::stol(x);
  }
  return static_cast<double>(ut + st) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

void run(const std::string& config, const std::string& surface, double seconds) {
  rig::test::SimProcess sim(config);
  if (surface != "table") rig::test::control(sim.path("control"), {{"cmd", "surface"}, {"name", surface}});
  const int kit = open_pty(sim.path("evalkit")), stand = open_pty(sim.path("stand"));
  sockaddr_in motive{};
  const int mocap = udp_to(sim.path("natnet"), false, &motive), cf = udp_to(sim.path("crtp_udp"), true);
  // Mocap: NAT_CONNECT in its empty-payload form.
  ::sendto(mocap, "\x00\x00\x00\x00", 4, 0, reinterpret_cast<sockaddr*>(&motive), sizeof motive);
  // Crazyflie: three log blocks at 10 ms over the first TOC ids (ids 0..17 exist).
  for (int b = 1; b <= 3; ++b) {
    std::string c = {0x5D, 0x06, static_cast<char>(b)};
    for (int v = 0; v < 5; ++v) {
      const int id = (b - 1) * 5 + v;
      c += {static_cast<char>(0x77), static_cast<char>(id), 0};
    }
    put(cf, c);
    put(cf, std::string{0x5D, 0x03, static_cast<char>(b), 1});
  }
  // Stand: unlock, then back-and-forth moves queued; the kit streams continuously.
  put(stand, "\x18");
  put(stand, "$X\n");
  for (int i = 0; i < 20; ++i) put(stand, i % 2 ? "G1 X-100 F30000\n" : "G1 X-700 F30000\n");
  put(kit, "!mode binary\n!cfg samples=330 first=250 count=80\n!start\n");

  long kit_bytes = 0, frames = 0, logs = 0;
  char buf[65536];
  const auto t_start = Clock::now();
  auto next_poll = t_start, next_keep = t_start;
  const double cpu0 = cpu_seconds(sim.pid());
  while (Clock::now() - t_start < std::chrono::duration<double>(seconds)) {
    pollfd p[4] = {{kit, POLLIN, 0}, {stand, POLLIN, 0}, {mocap, POLLIN, 0}, {cf, POLLIN, 0}};
    ::poll(p, 4, 20);
    if (p[0].revents & POLLIN) kit_bytes += std::max<ssize_t>(0, ::read(kit, buf, sizeof buf));
    if (p[1].revents & POLLIN) (void)!::read(stand, buf, sizeof buf);
    if (p[2].revents & POLLIN) frames += ::recv(mocap, buf, sizeof buf, 0) > 100;
    if (p[3].revents & POLLIN) logs += ::recv(cf, buf, sizeof buf, 0) > 0 && (buf[0] | 0x0C) == 0x5E;
    const auto now = Clock::now();
    if (now >= next_poll) {
      put(stand, "?");
      next_poll = now + std::chrono::milliseconds(200);
    }
    if (now >= next_keep) {  // CRTP traffic keeps the link (and its log blocks) alive
      put(cf, std::string{static_cast<char>(0xFD), 0x00});
      next_keep = now + std::chrono::milliseconds(250);
    }
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();
  const double cpu = cpu_seconds(sim.pid()) - cpu0;
  const long rss = rig::test::rss_kb(sim.pid());
  std::printf(
      "  %-7s %5.1f s: rig-sim CPU %5.1f %% of one core, RSS %5.1f MB | kit %5.0f pairs/s (%.0f kB/s), mocap %4.0f Hz, "
      "CF logs %4.0f packets/s\n",
      surface.c_str(), wall, 100 * cpu / wall, rss / 1024.0, kit_bytes / 352.0 / 2 / wall, kit_bytes / wall / 1e3,
      frames / wall, logs / wall);
  ::close(kit);
  ::close(stand);
  ::close(mocap);
  ::close(cf);
}

}  // namespace

int main() {
  // The shipped sim config with NatNet at its maximum rate.
  nlohmann::json cfg;
  std::ifstream(std::string(RIG_SOURCE_DIR) + "/fixtures/sim.json") >> cfg;
  cfg["natnet"]["rate_hz"] = 360;
  cfg["world"]["surfaces_dir"] = std::string(RIG_SOURCE_DIR) + "/fixtures/surfaces";
  const std::string path = "/tmp/batrig-bench-sim-" + std::to_string(::getpid()) + ".json";
  std::ofstream(path) << cfg.dump(2);
  std::printf(
      "rig-sim, all devices at full rate (kit at the physical pair limit, mocap 360 Hz, CF logs 100 Hz x 3 blocks)\n");
  run(path, "table", 8);
  run(path, "carpet", 8);
  std::remove(path.c_str());
  return 0;
}
