#pragma once
// C++20 coroutine adapter for callback APIs that complete with a Result: drivers and rigd write
// request sequences as straight-line co_await code over their callback-based operations.
// The operation must complete exactly once, on the io_context's thread; it may complete inside
// the call. Header-only (Boost.Asio); no I/O of its own.

#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <utility>

#include <boost/asio/async_result.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/this_coro.hpp>
#include <boost/asio/use_awaitable.hpp>

#include "rig/core/result.hpp"
#include "rig/core/time.hpp"

namespace rig {

/// co_await an operation `op(std::function<void(Result<T>)>)` for its result.
/// (Status operations: await_result<Done>.)
template <class T, class Op>
boost::asio::awaitable<Result<T>> await_result(Op op) {
  return boost::asio::async_initiate<decltype(boost::asio::use_awaitable), void(Result<T>)>(
      [op = std::move(op)](auto handler) mutable {
        // std::function needs a copyable callable; the handler is move-only.
        auto h = std::make_shared<decltype(handler)>(std::move(handler));
        op([h](Result<T> r) mutable { std::move (*h)(std::move(r)); });
      },
      boost::asio::use_awaitable);
}

/// co_await a Status operation `op(std::function<void(Status)>)`.
template <class Op>
boost::asio::awaitable<Status> await_status(Op op) {
  return await_result<Done>(std::move(op));
}

/// Waits `s` seconds on the awaiting coroutine's executor.
inline boost::asio::awaitable<void> sleep_for(double s) {
  boost::asio::steady_timer t(co_await boost::asio::this_coro::executor);
  t.expires_after(seconds(s));
  boost::system::error_code ec;
  co_await t.async_wait(boost::asio::redirect_error(boost::asio::use_awaitable, ec));
}

namespace detail {
inline boost::asio::awaitable<void> deliver(boost::asio::awaitable<Status> sequence,
                                            std::shared_ptr<std::function<void(Status)>> done) {
  Status s = co_await std::move(sequence);
  std::exchange(*done, nullptr)(std::move(s));
}
}  // namespace detail

/// Runs a request sequence on `io` and hands its Status to `done` (the callback face of a
/// coroutine). It starts at once when called on the io_context's thread, else when it runs.
inline void run_sequence(boost::asio::io_context& io, boost::asio::awaitable<Status> sequence,
                         std::function<void(Status)> done, std::string what = "request sequence") {
  // co_spawn wants a default-constructible result, which Status is not: deliver it ourselves.
  auto d = std::make_shared<std::function<void(Status)>>(std::move(done));
  boost::asio::co_spawn(io, detail::deliver(std::move(sequence), d), [d, what = std::move(what)](std::exception_ptr e) {
    if (e && *d) std::exchange(*d, nullptr)(Error{Errc::kPermanent, what + " failed unexpectedly"});
  });
}

}  // namespace rig
