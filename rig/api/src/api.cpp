#include "rig/api/api.hpp"

#include "export_stream.hpp"
#include "request.hpp"
#include "status_push.hpp"

namespace rig::api {

ApiContext::ApiContext(boost::asio::io_context& i, daemon::Daemon& d, storage::ReaderPool& r)
    : io(i), daemon(d), readers(r) {}
ApiContext::~ApiContext() = default;

void add_api_routes(http::Router& router, ApiContext& ctx) {
  add_status_routes(router, ctx);
  add_event_routes(router, ctx);
  add_control_routes(router, ctx);
  add_query_routes(router, ctx);
  add_job_routes(router, ctx);
  add_calibration_routes(router, ctx);
  add_analysis_routes(router, ctx);
  add_health_routes(router, ctx);
}

}  // namespace rig::api
