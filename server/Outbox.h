#pragma once
// Sends replies through the ROUTER without losing or reordering them. ROUTER_MANDATORY makes a
// send to a full peer fail with EAGAIN (instead of ZeroMQ dropping it) and a send to a peer that
// has disconnected fail with EHOSTUNREACH. A message that would block waits in its client's
// backlog and is retried with exponential backoff, and later messages for that client queue
// behind it; an unreachable client's backlog is dropped and its work cancelled (peerGone).
// I/O thread only.
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "ReplyChannel.h"
#include "SendWindow.h"

namespace epivol::server {

class Outbox {
 public:
  struct Callbacks {
    std::function<void(ReplyKind)> delivered;  // handed to ZeroMQ
    std::function<void(const std::string& peer)> peerGone;
  };
  Outbox(zmq::socket_t& router, SendWindow& window, Callbacks callbacks)
      : router_(router), window_(window), callbacks_(std::move(callbacks)) {}

  // windowBytes: what the render thread acquired in the SendWindow for this message (0 for the
  // I/O thread's own replies); released once the message is handed over or dropped.
  void send(const std::string& peer, ReplyKind kind, std::vector<zmq::message_t> message,
            std::uint64_t windowBytes);
  void retryDue();
  // Time until the earliest retry, for the poll timeout; nothing when no backlog waits.
  std::optional<std::chrono::milliseconds> untilNextRetry() const;
  std::size_t waiting() const;  // messages in all backlogs
  std::size_t waiting(const std::string& peer) const;  // messages in the peer's backlog

 private:
  struct Pending {
    ReplyKind kind;
    std::vector<zmq::message_t> message;
    std::uint64_t windowBytes;
  };
  struct Backlog {
    std::deque<Pending> messages;
    std::chrono::steady_clock::time_point nextTry;
    std::chrono::milliseconds backoff{1};  // doubles per failed retry, up to 100 ms
  };
  enum class Attempt { Sent, WouldBlock, Unreachable };

  Attempt attempt(const std::string& peer, Pending& pending);
  void handedOver(const std::string& peer, const Pending& pending);
  void forget(const std::string& peer, Pending* also = nullptr);
  void drain(std::map<std::string, Backlog>::iterator it);

  zmq::socket_t& router_;
  SendWindow& window_;
  Callbacks callbacks_;
  std::map<std::string, Backlog> backlogs_;
  // Peers already reported gone: replies still in flight for them (the running job's, until it
  // stops) are dropped without another report. Bounded, and a peer leaves it when a send to it
  // succeeds again (a client that reconnected with its own ZMQ_ROUTING_ID).
  std::deque<std::string> gone_;
};

}  // namespace epivol::server
