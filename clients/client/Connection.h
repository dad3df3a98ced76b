#pragma once
// A client connection to epivold: one DEALER socket speaking EPV1, with bounded retries (the
// Lazy Pirate pattern of the ZeroMQ guide: on a timeout the socket is closed and reopened, since
// a DEALER that lost its server may keep a request queued that will never be answered) and the
// socket monitor's events turned into clear messages: server down, wrong server key, client key
// not allowed, CURVE on one side only. No ZeroMQ type appears here.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>

#include "epivol/protocol/Codec.h"
#include "epivol/protocol/CurveKeys.h"

namespace epivol::client {

struct CurveKeys {
  std::string serverPublicKey;    // Z85
  protocol::CurveKeyPair client;  // this client's pair; its public key must be on --allow
};

struct ConnectionOptions {
  std::string endpoint = "tcp://127.0.0.1:7878";
  std::optional<CurveKeys> curve;
  std::chrono::milliseconds timeout{5000};  // for one reply
  int attempts = 3;                         // sends of a request, the first included
};

// No answer could be had: the server is down or unreachable, the security handshake failed, or
// the server went silent. The message says which, for people.
class ConnectionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Connection {
 public:
  explicit Connection(ConnectionOptions options);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // A request that is safe to repeat (any but render): sent, then sent again on a fresh socket
  // after each timeout, up to options.attempts times. Returns its final reply, which may be an
  // error reply; throws ConnectionError when none came.
  protocol::DecodedReply call(const protocol::Request& request,
                              std::span<const std::uint8_t> payload = {});

  // A render. Repeated like call() only until `accepted` arrives: before it the server holds no
  // work a repeat could duplicate. Every reply before the final one (accepted, slices, quilt)
  // goes to onReply; the final one (done or error) is returned. After `accepted`, a silence
  // longer than streamTimeout or a lost connection is a ConnectionError. Once *cancel turns
  // true a cancel request is sent (once) and the render's final reply is still awaited.
  protocol::DecodedReply stream(const protocol::RenderRequest& request,
                                const std::function<void(const protocol::DecodedReply&)>& onReply,
                                std::chrono::milliseconds streamTimeout,
                                const std::atomic<bool>* cancel = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epivol::client
