#pragma once
// rigd --check-bench: opens every device a bench file names, identifies it and checks it against
// the bench, one line per check with what to do about a failure. For a lab setting up a real
// bench (README "Real bench"); the simulated bench checks the same way against rig-sim.
//
// Checks (README "Real bench"): the stand's port and Grbl banner, its build
// info (`$I`) and `$$` against the bench's grbl_settings (never written here, whatever
// write_settings says); the kit's `!hello` (firmware, sensors, f_op) and the bench's sensor_a and
// sensor_b among its sensors; mocap's server info and the rigid body; the Crazyflie's link,
// protocol version, Flow deck, and over a radio the ACK rate. A device that fails to open is
// one failed line; the others are still checked. Threading: runs `io` on the calling thread
// until done; nothing else may run on it meanwhile.

#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>

#include "rig/daemon/device_set.hpp"
#include "rig/sweep/bench.hpp"

namespace rig::daemon {

struct CheckLine {
  std::string device, check, result;
  bool pass = false;
  std::string fix;  ///< what to do when it failed
};

/// `ep`: the resolved endpoints; an endpoint that could not be resolved is passed as the error
/// text prefixed with "!" (a port not found by its USB identity), and fails its device's first line.
std::vector<CheckLine> check_bench(boost::asio::io_context& io, const sweep::Bench& bench, const Endpoints& ep);
/// The table rigd prints: one line per check, PASS/FAIL, the result and the fix.
std::string format_check_table(const std::vector<CheckLine>& lines);

}  // namespace rig::daemon
