#pragma once
// Errors as values at device and API boundaries (docs/architecture.md §1.6). The code tells the
// caller what to do next:
//
//   Timeout        no answer in time            retry within the retry budget, then escalate
//   Transient      garbled/short frame, CRC     retry allowed
//   Rejected       the device refused (error:N) do not retry; report
//   Permanent      unsupported or misconfigured disable until reconnect
//   Disconnected   port or peer gone            lifecycle error; reconnect
//   InvalidArgument caller bug (e.g. beyond limits) fix the caller
//   Cancelled      stop, e-stop or shutdown     not an error for the sweep log
//   NotFound       no such job, run, calibration  (the API's 404) check the name
//
// Header-only, no I/O; any thread.

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace rig {

enum class Errc { kTimeout, kTransient, kRejected, kPermanent, kDisconnected, kInvalidArgument, kCancelled, kNotFound };

inline const char* to_string(Errc e) {
  switch (e) {
    case Errc::kTimeout:
      return "timeout";
    case Errc::kTransient:
      return "transient";
    case Errc::kRejected:
      return "rejected";
    case Errc::kPermanent:
      return "permanent";
    case Errc::kDisconnected:
      return "disconnected";
    case Errc::kInvalidArgument:
      return "invalid_argument";
    case Errc::kCancelled:
      return "cancelled";
    case Errc::kNotFound:
      return "not_found";
  }
  return "?";
}

struct Error {
  Errc code;
  std::string message;  ///< names the device, the request and the reason
  std::string what() const { return std::string(to_string(code)) + ": " + message; }
};

template <class T>
class Result {
 public:
  Result(T v) : v_(std::move(v)) {}      // NOLINT(google-explicit-constructor)
  Result(Error e) : v_(std::move(e)) {}  // NOLINT(google-explicit-constructor)
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  const T& value() const& {
    assert(ok());
    return std::get<0>(v_);
  }
  T& value() & {
    assert(ok());
    return std::get<0>(v_);
  }
  const T& operator*() const& { return value(); }
  const T* operator->() const { return &value(); }
  const Error& error() const {
    assert(!ok());
    return std::get<1>(v_);
  }

 private:
  std::variant<T, Error> v_;
};

struct Done {};  ///< the value of a successful operation that returns nothing
using Status = Result<Done>;
inline Status ok_status() {
  return Done{};
}

}  // namespace rig
