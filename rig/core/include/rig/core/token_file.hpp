#pragma once
// The API token's file, as rigd and rigctl both read it: the first line, without its line end
// or trailing spaces. Blocking file read; errors name the path.

#include <fstream>
#include <string>

#include "rig/core/result.hpp"

namespace rig {

inline Result<std::string> read_token_file(const std::string& path) {
  std::ifstream in(path);
  std::string t;
  if (!in || !std::getline(in, t)) return Error{Errc::kInvalidArgument, "cannot read the token file " + path};
  while (!t.empty() && (t.back() == '\r' || t.back() == ' ')) t.pop_back();
  return t;
}

}  // namespace rig
