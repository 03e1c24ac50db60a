#include "rig/core/unix_request.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <sys/time.h>

#include <cerrno>
#include <cstring>

namespace rig {

Result<std::string> unix_line_request(const std::string& path, const std::string& line) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  if (fd < 0) return Error{Errc::kDisconnected, "socket: " + std::string(std::strerror(errno))};
  // A hung peer must not hold the caller's worker forever.
  const timeval limit{static_cast<time_t>(kUnixRequestTimeoutS), 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &limit, sizeof limit);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return Error{Errc::kDisconnected, "cannot reach " + path};
  }
  const std::string out = line + "\n";
  if (::write(fd, out.data(), out.size()) != static_cast<ssize_t>(out.size())) {
    ::close(fd);
    return Error{Errc::kDisconnected, "cannot write to " + path};
  }
  std::string reply;
  char c = 0;
  ssize_t n = 0;
  while ((n = ::read(fd, &c, 1)) == 1 && c != '\n') reply += c;
  ::close(fd);
  if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
    return Error{Errc::kTimeout, "no reply from " + path + " within " + std::to_string(kUnixRequestTimeoutS) + " s"};
  return reply;
}

}  // namespace rig
