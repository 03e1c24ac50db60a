// rigd as a service: HTTPS with the bench's certificate (made by openssl here), rigctl over https
// and over IPv6 loopback, the access log (no token in it), and the systemd notification protocol
// (READY, WATCHDOG, STOPPING) received on a socket this test binds as $NOTIFY_SOCKET.
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <poll.h>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "child_process.hpp"
#include "protocols/json_fields.hpp"
#include "rig/http/client.hpp"
#include "rigd_process.hpp"
#include "shell.hpp"

namespace fs = std::filesystem;
using rig::test::ChildProcess;
using rig::test::sh;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    char t[] = "/tmp/rigd-service-XXXXXX";
    path = ::mkdtemp(t);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

/// bench-sim.json with absolute paths, a database in `dir` and `api` merged in.
fs::path write_bench(const fs::path& dir, const nlohmann::json& api) {
  auto b = rig::protocols::read_json_file(RIG_SOURCE_DIR "/fixtures/bench-sim.json");
  b["sim_config"] = RIG_SOURCE_DIR "/fixtures/sim.json";
  b["database"] = (dir / "rig.sqlite").string();
  b["api"].update(api);
  const fs::path p = dir / "bench.json";
  std::ofstream(p) << b.dump(2);
  return p;
}

/// The port in rigd's "listening on <prefix>PORT/" line.
int port_after(ChildProcess& p, const std::string& prefix) {
  REQUIRE(p.read_until(prefix, 30));
  p.read_until("/ (web page", 5);
  const auto& t = p.text();
  return std::stoi(t.substr(t.find(prefix) + prefix.size()));
}

bool ipv6_loopback() {
  const int fd = ::socket(AF_INET6, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in6 a{};
  a.sin6_family = AF_INET6;
  a.sin6_addr = in6addr_loopback;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

const std::string kRigctl = RIG_BIN_DIR "/rigctl";

}  // namespace

TEST_CASE("rigd serves HTTPS with the bench's certificate and rigctl trusts it only with --cacert") {
  TempDir tmp;
  const fs::path cert = tmp.path / "cert.pem", key = tmp.path / "key.pem";
  const auto [made, made_out] =
      sh("openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout " + key.string() +
         " -out " + cert.string() + " -days 2 -subj /CN=localhost -addext subjectAltName=IP:127.0.0.1,DNS:localhost");
  INFO(made_out);
  REQUIRE(made == 0);
  const auto bench = write_bench(tmp.path, {{"tls_cert", cert.string()}, {"tls_key", key.string()}});
  // access=debug: failed handshakes are logged at debug (a port scan must not flood the log).
  ChildProcess rigd(
      {RIG_BIN_DIR "/rigd", "--bench", bench.string(), "--http", "127.0.0.1:0", "--log-level", "info,access=debug"});
  const int port = port_after(rigd, "listening on https://127.0.0.1:");
  const std::string url = "https://127.0.0.1:" + std::to_string(port);

  // Plain HTTP to the TLS port gets no answer, and rigd logs the failed handshake (the first one).
  rig::http::Url plain;
  plain.port = static_cast<uint16_t>(port);
  const auto r = rig::http::request(plain, "GET", "/api/v1/status", "", {}, 10);
  CHECK((!r || r->status == 0));
  CHECK(rigd.read_until("TLS handshake failed"));

  const auto [ok, ok_out] = sh(kRigctl + " --url " + url + " --cacert " + cert.string() + " --token " +
                               rig::test::kSimToken + " --json status");
  INFO(ok_out);
  CHECK(ok == 0);
  CHECK(nlohmann::json::parse(ok_out, nullptr, false).contains("state"));
  // A proxy from the environment is never used for a loopback rigd (this one answers nothing).
  const auto [proxied, proxied_out] = sh("https_proxy=http://127.0.0.1:1 http_proxy=http://127.0.0.1:1 " + kRigctl +
                                         " --url " + url + " --cacert " + cert.string() + " status");
  INFO(proxied_out);
  CHECK(proxied == 0);

  // The system's CAs do not know a self-signed certificate: refused, saying what to do.
  const auto [untrusted, untrusted_out] = sh(kRigctl + " --url " + url + " status");
  CHECK(untrusted == 3);
  CHECK_THAT(untrusted_out, Catch::Contains("TLS") && Catch::Contains("--cacert"));

  // The access log has the request, who (a token was presented), never the token.
  CHECK(rigd.read_until("GET /api/v1/status [GET /api/v1/status] 200"));
  CHECK_THAT(rigd.text(), Catch::Contains("ms token"));
  CHECK(rigd.text().find(rig::test::kSimToken) == std::string::npos);
}

TEST_CASE("a bench whose key does not match its certificate is refused at start naming the files") {
  TempDir tmp;
  const fs::path cert = tmp.path / "cert.pem", key = tmp.path / "key.pem", other = tmp.path / "other.pem";
  const std::string gen =
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 -subj /CN=x ";
  REQUIRE(sh(gen + "-keyout " + key.string() + " -out " + cert.string()).first == 0);
  REQUIRE(sh(gen + "-keyout " + other.string() + " -out " + (tmp.path / "c2.pem").string()).first == 0);
  const auto bench = write_bench(tmp.path, {{"tls_cert", cert.string()}, {"tls_key", other.string()}});
  ChildProcess rigd({RIG_BIN_DIR "/rigd", "--bench", bench.string(), "--http", "127.0.0.1:0"});
  CHECK(rigd.wait(60) == 2);
  CHECK_THAT(rigd.text(), Catch::Contains("cannot load the private key " + other.string()) &&
                              Catch::Contains("key values mismatch"));
}

TEST_CASE("rigd listens on IPv6 loopback and rigctl reaches it by a bracketed URL") {
  if (!ipv6_loopback()) {
    WARN("this machine has no IPv6 loopback: nothing to test");
    return;
  }
  ChildProcess rigd({RIG_BIN_DIR "/rigd", "--bench", RIG_SOURCE_DIR "/fixtures/bench-sim.json", "--http", "[::1]:0",
                     "--db", rig::test::temp_db()});
  const int port = port_after(rigd, "listening on http://[::1]:");
  const auto [code, out] = sh(kRigctl + " --url http://[::1]:" + std::to_string(port) + " --json status");
  INFO(out);
  CHECK(code == 0);
  CHECK(nlohmann::json::parse(out, nullptr, false).contains("state"));
  CHECK(rigd.read_until("[access] ::1:"));  // the access log names the IPv6 peer
}

namespace {

/// $NOTIFY_SOCKET for one rigd: a datagram socket at a path in `dir`.
struct NotifySocket {
  int fd = -1;
  std::string path;
  explicit NotifySocket(const fs::path& dir) : path((dir / "notify.sock").string()) {
    fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  }
  ~NotifySocket() { ::close(fd); }
  /// The next datagram, or "" when none comes within `deadline_s`.
  std::string next(double deadline_s) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(deadline_s * 1000)) <= 0) return "";
    char b[4096];
    const ssize_t n = ::recv(fd, b, sizeof b, 0);
    return n > 0 ? std::string(b, static_cast<std::size_t>(n)) : "";
  }
  /// Datagrams until one contains `needle` (returned), or "" at the deadline.
  std::string until(const std::string& needle, double deadline_s = 30) {
    for (std::string m = next(deadline_s); !m.empty(); m = next(deadline_s))
      if (m.find(needle) != std::string::npos) return m;
    return "";
  }
};

}  // namespace

TEST_CASE("under systemd rigd says READY once it listens and pings the watchdog and says STOPPING at SIGTERM") {
  TempDir tmp;
  NotifySocket ns(tmp.path);
  // WatchdogSec=0.4 s: rigd pings every 0.2 s from its I/O thread.
  ChildProcess rigd({"/usr/bin/env", "NOTIFY_SOCKET=" + ns.path, "WATCHDOG_USEC=400000", RIG_BIN_DIR "/rigd", "--bench",
                     RIG_SOURCE_DIR "/fixtures/bench-sim.json", "--http", "127.0.0.1:0", "--db", rig::test::temp_db()});
  const std::string ready = ns.until("READY=1");
  REQUIRE_FALSE(ready.empty());
  const std::string tag = "STATUS=idle, serving http://127.0.0.1:";
  REQUIRE_THAT(ready, Catch::Contains(tag));
  // READY means the API answers already: ask it at once, at the port READY names.
  rig::http::Url u;
  u.port = static_cast<uint16_t>(std::stoi(ready.substr(ready.find(tag) + tag.size())));
  const auto health = rig::http::request(u, "GET", "/healthz");
  REQUIRE(health);
  CHECK(health->status > 0);
  CHECK_FALSE(ns.until("WATCHDOG=1").empty());
  CHECK_FALSE(ns.until("WATCHDOG=1").empty());
  REQUIRE(::kill(rigd.pid(), SIGTERM) == 0);
  const std::string stopping = ns.until("STOPPING=1");
  CHECK_THAT(stopping, Catch::Contains("STATUS=SIGTERM"));
  CHECK(rigd.wait(60) == 0);  // a service asked to stop has succeeded
}

TEST_CASE("with protected reads the event stream admits a fresh ticket and refuses a forged one") {
  TempDir tmp;
  const auto bench = write_bench(tmp.path, {{"protect_reads", true}});
  ChildProcess rigd({RIG_BIN_DIR "/rigd", "--bench", bench.string(), "--http", "127.0.0.1:0"});
  rig::http::Url u;
  u.port = static_cast<uint16_t>(port_after(rigd, "listening on http://127.0.0.1:"));
  const std::vector<std::string> auth = {"Authorization: Bearer " + rig::test::kSimToken};
  const auto no_token = rig::http::request(u, "POST", "/api/v1/events/ticket", "{}");
  REQUIRE(no_token);
  CHECK(no_token->status == 401);  // a ticket is a read like any other
  const auto t = rig::http::request(u, "POST", "/api/v1/events/ticket", "{}", auth);
  REQUIRE(t);
  REQUIRE(t->status == 200);
  const std::string ticket = nlohmann::json::parse(t->body)["ticket"];
  CHECK(ticket.find(rig::test::kSimToken) == std::string::npos);

  std::string first;
  const auto ok = rig::http::stream_events(u, "/api/v1/events?ticket=" + ticket, {},
                                           [&](const std::string& ev, const std::string&) {
                                             first = ev;
                                             return false;
                                           });
  REQUIRE(ok);
  CHECK(*ok == 200);
  CHECK(first == "status");
  // A ticket admits the stream only: a read route still wants the token.
  const auto status_by_ticket = rig::http::request(u, "GET", "/api/v1/status?ticket=" + ticket);
  REQUIRE(status_by_ticket);
  CHECK(status_by_ticket->status == 401);
  // The same expiry with another signature, and no ticket at all: 401.
  const std::string forged = ticket.substr(0, ticket.find('.') + 1) + std::string(64, '0');
  for (const std::string& target : {"/api/v1/events?ticket=" + forged, std::string("/api/v1/events")}) {
    const auto refused =
        rig::http::stream_events(u, target, {}, [](const std::string&, const std::string&) { return false; });
    REQUIRE(refused);
    CHECK(*refused == 401);
  }
}

TEST_CASE("a device logger at trace shows that device's serial traffic in hex while the others stay quiet") {
  ChildProcess rigd({RIG_BIN_DIR "/rigd", "--bench", RIG_SOURCE_DIR "/fixtures/bench-sim.json", "--http", "127.0.0.1:0",
                     "--db", rig::test::temp_db(), "--log-level", "info,stand=trace"});
  // After its banner the stand is asked for its settings: "$$\n" is 24 24 0a.
  CHECK(rigd.read_until("trace [stand] tx 3 B: 24 24 0a", 30));
  CHECK(rigd.read_until("trace [stand] rx ", 30));
  CHECK(rigd.text().find("[kit] tx") == std::string::npos);
}
