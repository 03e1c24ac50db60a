#pragma once
// Starting a child program with its output on a pipe: rigd starting rig-sim, the tests starting
// rigd, rig-sim and the tools. One fork/exec, so the descriptor and signal details live in one
// place. Blocking (fork + exec), any thread; errors as values.

#include <string>
#include <vector>

#include "rig/core/result.hpp"

namespace rig {

enum class ChildStderr {
  kInherit,  ///< the child writes to our stderr
  kMerge,    ///< into the same pipe as stdout
  kPipe,     ///< a pipe of its own (Child::err)
};

struct Child {
  int pid = -1;
  int out = -1;  ///< read end of the child's stdout
  int err = -1;  ///< read end of its stderr (ChildStderr::kPipe only)
};

/// Runs argv[0] (a path) with argv. `die_with_parent`: the child gets SIGTERM when we die, even
/// by kill -9 (Linux PR_SET_PDEATHSIG). The caller owns the descriptors and reaps the child.
Result<Child> spawn(const std::vector<std::string>& argv, ChildStderr stderr_mode, bool die_with_parent = false);

}  // namespace rig
