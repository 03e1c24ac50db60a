#pragma once
// co_await work on a worker pool and resume on the caller's executor (the I/O thread): for the
// point analysis and for blocking calls (the simulator's control socket) that must not stall the
// drivers. `f` runs on a pool thread and must not touch I/O-thread state; it returns a Result,
// which is moved back. Errors: an exception thrown by `f` becomes Error{kPermanent, what} (an
// exception on a pool thread would end the process).

#include <type_traits>
#include <utility>

#include <boost/asio/associated_executor.hpp>
#include <boost/asio/async_result.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/use_awaitable.hpp>

#include "rig/core/result.hpp"

namespace rig::daemon {

// Not a coroutine itself (GCC 12 double-destroys temporaries of `co_return co_await` on a lambda
// initiation): the handler's associated executor is the awaiting coroutine's.
template <class F>
boost::asio::awaitable<std::invoke_result_t<F>> offload(boost::asio::thread_pool& pool, F f) {
  using T = std::invoke_result_t<F>;
  return boost::asio::async_initiate<decltype(boost::asio::use_awaitable), void(T)>(
      [&pool, f = std::move(f)](auto handler) mutable {
        auto home = boost::asio::get_associated_executor(handler);
        boost::asio::post(pool, [home, f = std::move(f), h = std::move(handler)]() mutable {
          T v = Error{Errc::kPermanent, "worker: no result"};
          try {
            v = f();
          } catch (const std::exception& e) {
            v = Error{Errc::kPermanent, e.what()};
          }
          boost::asio::post(home, [h = std::move(h), v = std::move(v)]() mutable { std::move(h)(std::move(v)); });
        });
      },
      boost::asio::use_awaitable);
}

}  // namespace rig::daemon
