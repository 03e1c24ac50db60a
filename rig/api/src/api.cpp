#include "rig/api/api.hpp"

#include "request.hpp"

namespace rig::api {

void add_api_routes(http::Router& router, ApiContext& ctx) {
  add_status_routes(router, ctx);
  add_event_routes(router, ctx);
  add_control_routes(router, ctx);
  add_query_routes(router, ctx);
}

}  // namespace rig::api
