#pragma once
// The render thread's way out: it never touches the ROUTER, it pushes each encoded reply through
// an inproc PUSH socket to the I/O thread, which sends it on. One envelope format, written by
// ReplyChannel and read by readEnvelope:
//   frame 0  the ROUTER identity of the client
//   frame 1  one byte, the ReplyKind
//   2..      the EPV1 message (empty for WorkerStopped)
// Payload bytes are handed to ZeroMQ without a copy.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "epivol/protocol/Codec.h"

namespace epivol::server {

enum class ReplyKind : std::uint8_t {
  Progress = 'p',       // accepted, slice, quilt
  Final = 'f',          // the request's final reply
  FinalError = 'e',     // the request's final reply, an error
  WorkerStopped = 'x',  // the render thread is done; nothing follows
};

// Endpoint of the channel; the I/O thread binds its PULL there before the render thread starts.
inline constexpr const char* kReplyEndpoint = "inproc://epivold-replies";

class ReplyChannel {
 public:
  explicit ReplyChannel(zmq::context_t& context);  // connects a PUSH to kReplyEndpoint
  void send(const std::string& peer, ReplyKind kind, protocol::Frames message);

 private:
  zmq::socket_t socket_;
};

struct Envelope {
  std::string peer;
  ReplyKind kind = ReplyKind::Final;
  std::vector<zmq::message_t> message;  // the EPV1 frames, ready to send on
  std::uint64_t bytes = 0;              // their total size
};
// Nothing when the parts are not an envelope (a bug: logged by the caller).
std::optional<Envelope> readEnvelope(std::vector<zmq::message_t> parts);

// A protocol frame as a ZeroMQ message that owns the bytes (moved, not copied).
zmq::message_t toMessage(protocol::Frame frame);
std::uint64_t frameBytes(const protocol::Frames& frames);

}  // namespace epivol::server
