#include "Outbox.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "RequestLog.h"

namespace epivol::server {
namespace {

using Clock = std::chrono::steady_clock;

constexpr std::chrono::milliseconds kMaxBackoff{100};
// Renders are bounded by the SendWindow, but the I/O thread's own replies are not: a client
// that keeps sending pings and never reads would otherwise grow its backlog without end.
constexpr std::size_t kMaxBacklog = 10000;
constexpr std::size_t kRememberGone = 64;

}  // namespace

void Outbox::send(const std::string& peer, ReplyKind kind, std::vector<zmq::message_t> message,
                  std::uint64_t windowBytes) {
  Pending pending{kind, std::move(message), windowBytes};
  if (const auto it = backlogs_.find(peer); it != backlogs_.end()) {
    if (it->second.messages.size() >= kMaxBacklog) {
      spdlog::warn("client={} has {} replies waiting and reads none; dropping one", peerName(peer),
                   it->second.messages.size());
      window_.release(peer, windowBytes);
      return;
    }
    it->second.messages.push_back(std::move(pending));  // keeps the client's reply order
    return;
  }
  switch (attempt(peer, pending)) {
    case Attempt::Sent:
      handedOver(peer, pending);
      break;
    case Attempt::WouldBlock: {
      Backlog& backlog = backlogs_[peer];
      backlog.messages.push_back(std::move(pending));
      backlog.nextTry = Clock::now() + backlog.backoff;
      break;
    }
    case Attempt::Unreachable:
      forget(peer, &pending);
      break;
  }
}

Outbox::Attempt Outbox::attempt(const std::string& peer, Pending& pending) {
  try {
    if (!router_.send(zmq::buffer(peer), zmq::send_flags::sndmore | zmq::send_flags::dontwait)) {
      return Attempt::WouldBlock;
    }
  } catch (const zmq::error_t& e) {
    if (e.num() == EHOSTUNREACH) return Attempt::Unreachable;
    throw;
  }
  // Once the identity frame is taken the ROUTER takes the rest of the message whatever its
  // high-water mark (libzmq router.cpp checks the HWM on the first frame only).
  for (std::size_t i = 0; i < pending.message.size(); ++i) {
    const bool last = i + 1 == pending.message.size();
    router_.send(pending.message[i], (last ? zmq::send_flags::none : zmq::send_flags::sndmore) |
                                         zmq::send_flags::dontwait);
  }
  return Attempt::Sent;
}

void Outbox::handedOver(const std::string& peer, const Pending& pending) {
  if (!gone_.empty()) std::erase(gone_, peer);
  window_.release(peer, pending.windowBytes);
  callbacks_.delivered(pending.kind);
}

void Outbox::forget(const std::string& peer, Pending* also) {
  std::uint64_t bytes = also ? also->windowBytes : 0;
  std::size_t dropped = also ? 1 : 0;
  if (const auto it = backlogs_.find(peer); it != backlogs_.end()) {
    for (const Pending& pending : it->second.messages) bytes += pending.windowBytes;
    dropped += it->second.messages.size();
    backlogs_.erase(it);
  }
  window_.release(peer, bytes);
  if (std::find(gone_.begin(), gone_.end(), peer) != gone_.end()) {
    spdlog::debug("client={} is gone; dropped {} more replies for it", peerName(peer), dropped);
    return;
  }
  if (gone_.size() == kRememberGone) gone_.pop_front();
  gone_.push_back(peer);
  spdlog::info("client={} is gone; dropped {} replies for it and cancelled its work",
               peerName(peer), dropped);
  callbacks_.peerGone(peer);
}

void Outbox::drain(std::map<std::string, Backlog>::iterator it) {
  const std::string peer = it->first;
  Backlog& backlog = it->second;
  bool progressed = false;
  while (!backlog.messages.empty()) {
    switch (attempt(peer, backlog.messages.front())) {
      case Attempt::Sent:
        handedOver(peer, backlog.messages.front());
        backlog.messages.pop_front();
        // The client reads: retry soon. Backing off only while nothing moves keeps a stuck
        // client cheap without slowing a busy one (2000 pings, 64 in flight: 5.3 s with the
        // backoff growing across successes, as fast as 32 in flight without).
        backlog.backoff = std::chrono::milliseconds(1);
        progressed = true;
        break;
      case Attempt::WouldBlock:
        if (!progressed) backlog.backoff = std::min(backlog.backoff * 2, kMaxBackoff);
        backlog.nextTry = Clock::now() + backlog.backoff;
        return;
      case Attempt::Unreachable:
        forget(peer);
        return;
    }
  }
  backlogs_.erase(it);
}

void Outbox::retryDue() {
  const auto now = Clock::now();
  std::vector<std::string> due;
  for (const auto& [peer, backlog] : backlogs_) {
    if (backlog.nextTry <= now) due.push_back(peer);
  }
  for (const std::string& peer : due) {
    if (const auto it = backlogs_.find(peer); it != backlogs_.end()) drain(it);
  }
}

std::optional<std::chrono::milliseconds> Outbox::untilNextRetry() const {
  std::optional<Clock::time_point> next;
  for (const auto& [peer, backlog] : backlogs_) {
    if (!next || backlog.nextTry < *next) next = backlog.nextTry;
  }
  if (!next) return std::nullopt;
  return std::max(std::chrono::milliseconds(0),
                  std::chrono::ceil<std::chrono::milliseconds>(*next - Clock::now()));
}

std::size_t Outbox::waiting(const std::string& peer) const {
  const auto it = backlogs_.find(peer);
  return it == backlogs_.end() ? 0 : it->second.messages.size();
}

std::size_t Outbox::waiting() const {
  std::size_t count = 0;
  for (const auto& [peer, backlog] : backlogs_) count += backlog.messages.size();
  return count;
}

}  // namespace epivol::server
