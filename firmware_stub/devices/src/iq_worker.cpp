#include "sim/devices/iq_worker.hpp"

#include <future>

#include <boost/asio/post.hpp>

namespace rig::sim {

IqWorker::IqWorker(boost::asio::io_context& io, IqModel model)
    : io_(io), devices_(model.devices()), model_(std::make_shared<IqModel>(std::move(model))) {}

IqWorker::~IqWorker() {
  pool_.stop();
  pool_.join();
}

SchedOutcome IqWorker::elevate(const SchedRequest& req) {
  std::promise<SchedOutcome> got;
  auto f = got.get_future();
  boost::asio::post(pool_, [&got, req] { got.set_value(elevate_this_thread(req, 1)); });
  return f.get();
}

void IqWorker::submit(IqJob job, std::function<void(SynthRecord)> done) {
  boost::asio::post(pool_, [this, job = std::move(job), done = std::move(done), m = model_]() mutable {
    if (m->surface().name != job.surface.name) m->set_surface(job.surface);
    SynthRecord r;
    m->synthesize(*job.motion, job.cond, job.tx, job.rx, job.t_trig, job.odr, job.samples, r);
    boost::asio::post(io_, [done = std::move(done), r = std::move(r)]() mutable { done(std::move(r)); });
  });
}

}  // namespace rig::sim
