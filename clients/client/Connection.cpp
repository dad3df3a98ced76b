#include "Connection.h"

#include <spdlog/spdlog.h>

#include <cstring>
#include <zmq.hpp>
#include <zmq_addon.hpp>

namespace epivol::client {
namespace {

using Clock = std::chrono::steady_clock;

// ZMTP heartbeats on the DEALER too: a server that vanished without closing the connection (a
// crashed machine, a pulled cable) shows up as a disconnect instead of a long silence.
constexpr int kHeartbeatIntervalMs = 1000;
constexpr int kHeartbeatTimeoutMs = 5000;
// How often a wait wakes to look at the monitor and the cancel flag.
constexpr std::chrono::milliseconds kPollSlice{100};

std::string secondsText(std::chrono::milliseconds ms) {
  const auto tenths = ms.count() / 100;
  return std::to_string(tenths / 10) + (tenths % 10 ? "." + std::to_string(tenths % 10) : "") +
         " s";
}

}  // namespace

struct Connection::Impl {
  // What the socket monitor has told about the current socket.
  struct LinkState {
    bool connected = false;  // a TCP/IPC connection exists
    bool everConnected = false;
    bool handshaken = false;  // the ZMTP (and CURVE) handshake completed at least once
    int disconnects = 0;
    std::optional<std::string> fatal;  // a handshake failure that no retry can fix
  };

  explicit Impl(ConnectionOptions optionsIn) : options(std::move(optionsIn)) { open(); }
  ~Impl() { close(); }

  void open();
  void close();
  std::string nextId() { return std::to_string(++lastId); }
  void send(const std::string& id, const protocol::Request& request,
            std::span<const std::uint8_t> payload);
  // The next reply of any id, or nothing at `deadline`. `tick` runs every poll slice. Throws
  // ConnectionError when the monitor reports a handshake failure.
  std::optional<protocol::DecodedReply> receive(Clock::time_point deadline,
                                                const std::function<void()>& tick = {});
  void readMonitor();
  void onEvent(std::uint16_t event, std::uint32_t value);
  std::string silence() const;

  ConnectionOptions options;
  zmq::context_t context;
  std::optional<zmq::socket_t> socket;
  std::optional<zmq::socket_t> monitor;
  LinkState link;
  int opened = 0;
  std::uint64_t lastId = 0;
};

void Connection::Impl::open() {
  close();
  socket.emplace(context, zmq::socket_type::dealer);
  socket->set(zmq::sockopt::linger, 0);  // closing never waits for unsent requests
  socket->set(zmq::sockopt::heartbeat_ivl, kHeartbeatIntervalMs);
  socket->set(zmq::sockopt::heartbeat_timeout, kHeartbeatTimeoutMs);
  if (options.curve) {
    socket->set(zmq::sockopt::curve_serverkey, options.curve->serverPublicKey);
    socket->set(zmq::sockopt::curve_publickey, options.curve->client.publicKey);
    socket->set(zmq::sockopt::curve_secretkey, options.curve->client.secretKey);
  }
  const std::string monitorEndpoint = "inproc://epivol-client-monitor-" + std::to_string(++opened);
  if (zmq_socket_monitor(socket->handle(), monitorEndpoint.c_str(), ZMQ_EVENT_ALL) != 0) {
    throw zmq::error_t();
  }
  monitor.emplace(context, zmq::socket_type::pair);
  monitor->set(zmq::sockopt::linger, 0);
  monitor->connect(monitorEndpoint);
  link = {};
  try {
    socket->connect(options.endpoint);
  } catch (const zmq::error_t& e) {
    throw ConnectionError("cannot connect to " + options.endpoint + ": " + e.what());
  }
}

void Connection::Impl::close() {
  if (!socket) return;
  zmq_socket_monitor(socket->handle(), nullptr, 0);
  monitor.reset();
  socket.reset();
}

void Connection::Impl::send(const std::string& id, const protocol::Request& request,
                            std::span<const std::uint8_t> payload) {
  const protocol::Frames frames = protocol::encodeRequest(id, request, payload);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    socket->send(zmq::buffer(frames[i]),
                 i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
}

void Connection::Impl::onEvent(std::uint16_t event, std::uint32_t value) {
  const std::string& endpoint = options.endpoint;
  switch (event) {
    case ZMQ_EVENT_CONNECTED:
      link.connected = link.everConnected = true;
      break;
    case ZMQ_EVENT_DISCONNECTED:
      link.connected = false;
      ++link.disconnects;
      break;
    case ZMQ_EVENT_HANDSHAKE_SUCCEEDED:
      link.handshaken = true;
      break;
    case ZMQ_EVENT_HANDSHAKE_FAILED_AUTH:
      link.fatal = endpoint + " refused this client's CURVE key " +
                   (options.curve ? options.curve->client.publicKey : std::string()) + " (status " +
                   std::to_string(value) +
                   "): ask its operator to add the key to epivold's --allow file";
      break;
    case ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL:
      if (value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH) {
        link.fatal = options.curve
                         ? endpoint + " does not use CURVE: leave out --server-key and --client-key"
                         : endpoint + " requires CURVE: give --server-key and --client-key";
      } else if (value == ZMQ_PROTOCOL_ERROR_ZMTP_CRYPTOGRAPHIC) {
        link.fatal = "the CURVE handshake with " + endpoint +
                     " failed: --server-key is not that server's public key";
      } else {
        char code[16];
        std::snprintf(code, sizeof code, "0x%08x", value);
        link.fatal =
            "the handshake with " + endpoint + " failed (ZMTP protocol error " + code + ")";
      }
      break;
    case ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL:
      // The server dropped the connection mid-handshake: what a client sees when the server
      // cannot decrypt its CURVE hello, or (depending on timing) when only one side uses CURVE.
      link.fatal = "the handshake with " + endpoint + " failed: " +
                   (options.curve ? "check that --server-key is that server's public key and "
                                    "that it uses CURVE"
                                  : "the server may require CURVE: give --server-key and "
                                    "--client-key");
      break;
    default:
      break;
  }
}

void Connection::Impl::readMonitor() {
  while (true) {
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(*monitor, std::back_inserter(parts), zmq::recv_flags::dontwait)) {
      return;
    }
    // Frame 0: the event number (uint16) and its value (uint32), in host byte order.
    if (parts.empty() || parts[0].size() < 6) continue;
    std::uint16_t event = 0;
    std::uint32_t value = 0;
    std::memcpy(&event, parts[0].data(), sizeof event);
    std::memcpy(&value, parts[0].data<char>() + 2, sizeof value);
    onEvent(event, value);
  }
}

std::optional<protocol::DecodedReply> Connection::Impl::receive(Clock::time_point deadline,
                                                                const std::function<void()>& tick) {
  while (true) {
    readMonitor();
    if (link.fatal) throw ConnectionError(*link.fatal);
    if (tick) tick();
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return std::nullopt;
    zmq::pollitem_t items[] = {{socket->handle(), 0, ZMQ_POLLIN, 0},
                               {monitor->handle(), 0, ZMQ_POLLIN, 0}};
    try {
      zmq::poll(items, 2, std::min(left, kPollSlice));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;  // Ctrl-C: the tick sees the flag the handler set
      throw;
    }
    if (!(items[0].revents & ZMQ_POLLIN)) continue;
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(*socket, std::back_inserter(parts), zmq::recv_flags::dontwait)) {
      continue;
    }
    protocol::Frames frames;
    for (const zmq::message_t& part : parts) {
      frames.emplace_back(part.data<std::uint8_t>(), part.data<std::uint8_t>() + part.size());
    }
    protocol::DecodedReply reply = protocol::decodeReply(frames);
    if (reply.ok()) return reply;
    spdlog::warn("ignored a reply from {} that does not decode: {}", options.endpoint,
                 reply.error.message);
  }
}

std::string Connection::Impl::silence() const {
  const std::string& endpoint = options.endpoint;
  if (!link.everConnected) {
    return "cannot reach epivold at " + endpoint +
           ": nothing accepted the connection (is the "
           "daemon running, and is --server right?)";
  }
  if (!link.handshaken) {
    return "connected to " + endpoint + " but the handshake never completed: " +
           (options.curve
                ? std::string("check --server-key (the server's public key)")
                : std::string("the server may require CURVE (--server-key, --client-key)"));
  }
  return "epivold at " + endpoint + " did not answer within " + secondsText(options.timeout) +
         " (" + std::to_string(options.attempts) + (options.attempts == 1 ? " try)" : " tries)");
}

Connection::Connection(ConnectionOptions options)
    : impl_(std::make_unique<Impl>(std::move(options))) {}

Connection::~Connection() = default;

protocol::DecodedReply Connection::call(const protocol::Request& request,
                                        std::span<const std::uint8_t> payload) {
  Impl& im = *impl_;
  const std::string id = im.nextId();
  for (int attempt = 1; attempt <= im.options.attempts; ++attempt) {
    if (attempt > 1) {
      spdlog::warn("no reply from {} within {}; retrying ({}/{})", im.options.endpoint,
                   secondsText(im.options.timeout), attempt, im.options.attempts);
      im.open();
    }
    im.send(id, request, payload);
    const auto deadline = Clock::now() + im.options.timeout;
    while (auto reply = im.receive(deadline)) {
      if (reply->id == id) return std::move(*reply);
    }
  }
  throw ConnectionError(im.silence());
}

protocol::DecodedReply Connection::stream(
    const protocol::RenderRequest& request,
    const std::function<void(const protocol::DecodedReply&)>& onReply,
    std::chrono::milliseconds streamTimeout, const std::atomic<bool>* cancel) {
  Impl& im = *impl_;
  const std::string id = im.nextId();
  std::optional<std::string> cancelId;
  // Sent on the render's connection: the server reads the render before the cancel, so the
  // render's final reply always follows (CANCELLED, or its done if it was already finishing).
  const auto sendCancelOnce = [&] {
    if (cancel && *cancel && !cancelId) {
      cancelId = im.nextId();
      im.send(*cancelId, protocol::CancelRequest{id}, {});
    }
  };
  bool accepted = false;
  int disconnectsAtAccept = 0;
  for (int attempt = 1; !accepted; ++attempt) {
    if (attempt > im.options.attempts) throw ConnectionError(im.silence());
    if (attempt > 1) {
      if (cancelId) throw ConnectionError(im.silence());  // a repeat would undo the cancel
      spdlog::warn("render not accepted by {} within {}; sending it again ({}/{})",
                   im.options.endpoint, secondsText(im.options.timeout), attempt,
                   im.options.attempts);
      im.open();
    }
    im.send(id, request, {});
    const auto deadline = Clock::now() + im.options.timeout;
    while (auto reply = im.receive(deadline, sendCancelOnce)) {
      if (reply->id != id) continue;                                     // the cancel's own reply
      if (protocol::isFinal(*reply->message)) return std::move(*reply);  // e.g. BUSY
      accepted = true;
      disconnectsAtAccept = im.link.disconnects;
      onReply(*reply);
      break;
    }
  }
  // A disconnect means the server saw this connection go: it cancels the render, and what was
  // sent since is lost, so waiting on would only end in the timeout.
  const auto watch = [&] {
    sendCancelOnce();
    if (im.link.disconnects > disconnectsAtAccept) {
      throw ConnectionError("lost the connection to " + im.options.endpoint +
                            " during the render (the server cancels it)");
    }
  };
  while (true) {
    auto reply = im.receive(Clock::now() + streamTimeout, watch);
    if (!reply) {
      throw ConnectionError("epivold at " + im.options.endpoint + " sent nothing for " +
                            secondsText(streamTimeout) + " during the render");
    }
    if (reply->id != id) continue;
    if (protocol::isFinal(*reply->message)) return std::move(*reply);
    onReply(*reply);
  }
}

}  // namespace epivol::client
