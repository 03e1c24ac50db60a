#include "scripted_stream.hpp"

#include <algorithm>

#include <boost/asio/post.hpp>

namespace rig::test {

ScriptedStream& ScriptedStream::expect(std::string bytes, std::string reply) {
  script_.push_back({std::move(bytes), std::move(reply)});
  return *this;
}

ScriptedStream& ScriptedStream::always(std::string bytes, std::function<std::string()> reply) {
  rules_.push_back({std::move(bytes), std::move(reply)});
  return *this;
}

Status ScriptedStream::open(const std::string& path, unsigned) {
  if (refuse_) return *refuse_;
  if (path.empty()) return Error{Errc::kDisconnected, "cannot open '': no such file"};
  open_ = true;
  return ok_status();
}

void ScriptedStream::start(OnData on_data, OnError on_error) {
  on_data_ = std::move(on_data);
  on_error_ = std::move(on_error);
}

void ScriptedStream::write(std::string bytes) {
  if (!open_) return;
  written_.push_back(bytes);
  for (const auto& r : rules_) {
    if (r.bytes == bytes) return deliver(r.reply());
  }
  if (!script_.empty() && script_.front().expect == bytes) {
    std::string reply = std::move(script_.front().reply);
    script_.pop_front();
    return deliver(std::move(reply));
  }
  unexpected_.push_back(std::move(bytes));
}

void ScriptedStream::inject(std::string bytes) {
  deliver(std::move(bytes));
}

void ScriptedStream::deliver(std::string bytes) {
  const std::size_t n = chunk_ ? chunk_ : std::max<std::size_t>(bytes.size(), 1);
  for (std::size_t off = 0; off < bytes.size(); off += n) {
    boost::asio::post(io_, [this, alive = alive_, gen = gen_, chunk = bytes.substr(off, n)] {
      if (*alive && gen == gen_ && open_ && on_data_) on_data_(chunk);
    });
  }
}

void ScriptedStream::drop() {
  boost::asio::post(io_, [this, alive = alive_, gen = gen_] {
    if (!*alive || gen != gen_ || !open_) return;
    close();
    if (on_error_) on_error_(Error{Errc::kDisconnected, "scripted port: read failed: device vanished"});
  });
}

void ScriptedStream::close() {
  open_ = false;
  ++gen_;
}

}  // namespace rig::test
