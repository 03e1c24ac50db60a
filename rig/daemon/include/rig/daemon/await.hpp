#pragma once
// C++20 coroutine adapters for the drivers' completion callbacks, so the sweep runner reads like
// the experiment it runs. Each operation still completes exactly once, on the io_context.

#include <memory>

#include <boost/asio/async_result.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/this_coro.hpp>
#include <boost/asio/use_awaitable.hpp>

#include "rig/core/result.hpp"
#include "rig/core/time.hpp"

namespace rig::daemon {

/// co_await an operation `op(std::function<void(Status)>)`.
template <class Op>
boost::asio::awaitable<Status> await_status(Op op) {
  return boost::asio::async_initiate<decltype(boost::asio::use_awaitable), void(Status)>(
      [op = std::move(op)](auto handler) mutable {
        auto h = std::make_shared<decltype(handler)>(std::move(handler));
        op([h](Status s) mutable { std::move (*h)(std::move(s)); });
      },
      boost::asio::use_awaitable);
}

inline boost::asio::awaitable<void> sleep_for(double s) {
  boost::asio::steady_timer t(co_await boost::asio::this_coro::executor);
  t.expires_after(seconds(s));
  boost::system::error_code ec;
  co_await t.async_wait(boost::asio::redirect_error(boost::asio::use_awaitable, ec));
}

}  // namespace rig::daemon
