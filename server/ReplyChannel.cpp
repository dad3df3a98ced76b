#include "ReplyChannel.h"

#include <numeric>

namespace epivol::server {

zmq::message_t toMessage(protocol::Frame frame) {
  if (frame.empty()) return zmq::message_t();
  auto* owned = new protocol::Frame(std::move(frame));
  return zmq::message_t(
      owned->data(), owned->size(),
      [](void*, void* hint) { delete static_cast<protocol::Frame*>(hint); }, owned);
}

std::uint64_t frameBytes(const protocol::Frames& frames) {
  return std::accumulate(
      frames.begin(), frames.end(), std::uint64_t{0},
      [](std::uint64_t sum, const protocol::Frame& f) { return sum + f.size(); });
}

ReplyChannel::ReplyChannel(zmq::context_t& context) : socket_(context, zmq::socket_type::push) {
  // Bounded: the I/O thread reads everything up to WorkerStopped before it closes its end.
  socket_.set(zmq::sockopt::linger, 1000);
  socket_.connect(kReplyEndpoint);
}

void ReplyChannel::send(const std::string& peer, ReplyKind kind, protocol::Frames message) {
  const auto tag = static_cast<std::uint8_t>(kind);
  socket_.send(zmq::buffer(peer), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(&tag, 1),
               message.empty() ? zmq::send_flags::none : zmq::send_flags::sndmore);
  for (std::size_t i = 0; i < message.size(); ++i) {
    socket_.send(toMessage(std::move(message[i])),
                 i + 1 < message.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
}

std::optional<Envelope> readEnvelope(std::vector<zmq::message_t> parts) {
  if (parts.size() < 2 || parts[1].size() != 1) return std::nullopt;
  Envelope envelope;
  envelope.peer = parts[0].to_string();
  envelope.kind = static_cast<ReplyKind>(*parts[1].data<std::uint8_t>());
  switch (envelope.kind) {
    case ReplyKind::Progress:
    case ReplyKind::Final:
    case ReplyKind::FinalError:
    case ReplyKind::WorkerStopped:
      break;
    default:
      return std::nullopt;
  }
  for (std::size_t i = 2; i < parts.size(); ++i) {
    envelope.bytes += parts[i].size();
    envelope.message.push_back(std::move(parts[i]));
  }
  return envelope;
}

}  // namespace epivol::server
