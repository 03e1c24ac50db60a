#pragma once
// One request line over a Unix stream socket and its one reply line: rig-sim's control channel
// (the simulated operator in rigd, fault injection in the tests). Blocking: call it off the I/O
// thread. Errors: kDisconnected when the socket cannot be reached or the write fails; kTimeout
// when no reply line comes within kUnixRequestTimeoutS.

#include <string>

#include "rig/core/result.hpp"

namespace rig {

inline constexpr int kUnixRequestTimeoutS = 5;

/// Sends `line` (a newline is appended) and returns the reply up to its newline.
Result<std::string> unix_line_request(const std::string& path, const std::string& line);

}  // namespace rig
