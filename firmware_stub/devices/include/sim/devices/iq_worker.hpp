#pragma once
// Runs IQ synthesis off the I/O thread (the carpet costs about 1 ms per record). One worker
// thread owns the IqModel; jobs run in submission order, so a seed gives the same records, and
// each result is posted back to the io_context. Nothing else is shared between the threads.

#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/thread_pool.hpp>

#include "rig/core/scheduling.hpp"
#include "sim/acoustics/iq_model.hpp"

namespace rig::sim {

struct IqJob {
  std::shared_ptr<const Motion> motion;  ///< immutable snapshot
  PulseConditions cond;
  Surface surface;
  int tx = 0, rx = 0, odr = 2, samples = protocols::kRsMaxSamples;
  double t_trig = 0;
};

class IqWorker {
 public:
  IqWorker(boost::asio::io_context& io, IqModel model);
  ~IqWorker();
  /// `done` runs on the io_context with the record.
  void submit(IqJob job, std::function<void(SynthRecord)> done);
  /// Elevated scheduling for the worker thread, one priority step below the I/O thread's: the
  /// records are due 4 ms after their window ends, so synthesis keeps real time too. Blocks until
  /// the worker has applied it (start-up only).
  SchedOutcome elevate(const SchedRequest& req);
  /// Device draws (f_op, phases): fixed at construction, safe to read from any thread.
  const std::vector<SensorDevice>& devices() const { return devices_; }

 private:
  boost::asio::io_context& io_;
  std::vector<SensorDevice> devices_;
  std::shared_ptr<IqModel> model_;
  boost::asio::thread_pool pool_{1};
};

}  // namespace rig::sim
