#include "Server.h"

#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <future>
#include <optional>
#include <thread>
#include <variant>
#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "Outbox.h"
#include "RenderPlan.h"
#include "RequestError.h"
#include "RenderWorker.h"
#include "ReplyChannel.h"
#include "RequestLog.h"
#include "RequestQueue.h"
#include "SceneRegistry.h"
#include "SendWindow.h"
#include "ZapHandler.h"

// Debian's zmq.h keeps this option in its DRAFT section, but libzmq 4.3 implements it: with it,
// a ROUTER whose ZAP handler is missing refuses every client instead of admitting them all.
#ifndef ZMQ_ZAP_ENFORCE_DOMAIN
#define ZMQ_ZAP_ENFORCE_DOMAIN 93
#endif

namespace epivol::server {
namespace {

using Clock = std::chrono::steady_clock;
using protocol::ErrorCode;

constexpr const char* kControlEndpoint = "inproc://epivold-control";
// Messages taken from one socket before the loop looks at the others, so a flood of requests
// cannot starve the replies of the render thread (or the other way round).
constexpr int kBatch = 64;
// Replies waiting for one client (beyond ZeroMQ's 32) past which its new requests are BUSY.
constexpr std::size_t kBusyBacklog = 1000;
// What the I/O thread leaves of the stop deadline for closing sockets and the context.
constexpr std::chrono::milliseconds kCloseReserve{250};

// libzmq binds an ipc:// path by deleting whatever socket file is there, so a second daemon
// would silently take the first one's clients. Refuse when something still accepts on it.
void refuseLiveIpcSocket(const std::string& endpoint) {
  constexpr std::string_view kIpc = "ipc://";
  if (!endpoint.starts_with(kIpc)) return;
  const std::string path = endpoint.substr(kIpc.size());
  sockaddr_un address{};
  if (path.empty() || path.front() == '@' || path.size() >= sizeof address.sun_path) return;
  address.sun_family = AF_UNIX;
  std::memcpy(address.sun_path, path.c_str(), path.size() + 1);
  const int probe = socket(AF_UNIX, SOCK_STREAM, 0);
  const bool live = probe >= 0 && connect(probe, reinterpret_cast<const sockaddr*>(&address),
                                          sizeof address) == 0;
  if (probe >= 0) ::close(probe);
  if (live) throw std::runtime_error("cannot bind " + endpoint + ": another process listens there");
}

template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};

std::vector<zmq::message_t> toMessages(protocol::Frames frames) {
  std::vector<zmq::message_t> out;
  out.reserve(frames.size());
  for (protocol::Frame& frame : frames) out.push_back(toMessage(std::move(frame)));
  return out;
}

}  // namespace

struct Server::Impl {
  explicit Impl(const Config& configIn);
  ~Impl();

  // ---- I/O thread ----
  void ioLoop();
  void pollOnce();
  void beginStop(Clock::time_point deadline);
  void onRequest(std::vector<zmq::message_t>& parts);
  void onReply(std::vector<zmq::message_t> parts);
  void onPeerGone(const std::string& peer);
  protocol::DecodedRequest decode(const std::vector<zmq::message_t>& parts) const;
  void enqueue(const std::string& peer, const std::string& id, protocol::Request request,
               protocol::Payload payload, Clock::time_point received);
  void cancel(const std::string& peer, const std::string& id, const std::string& target,
              Clock::time_point received);
  void answer(const std::string& peer, const std::string& id, std::string_view type,
              const protocol::Reply& reply, Clock::time_point received);
  void answerError(const std::string& peer, const std::optional<std::string>& id,
                   std::string_view type, const protocol::ErrorInfo& error,
                   Clock::time_point received);
  void answerDuplicate(const std::string& peer, const std::string& id, std::string_view type,
                       Clock::time_point received);
  double uptimeS() const { return std::chrono::duration<double>(Clock::now() - started).count(); }

  const Config config;
  const Clock::time_point started = Clock::now();
  zmq::context_t context;
  RequestQueue queue{config.maxQueue};
  SceneRegistry scenes{config.gpuBudgetBytes};
  SendWindow window{config.clientWindowBytes,
                    std::max(kSendWindowTotalBytes, config.clientWindowBytes)};
  zmq::socket_t replies{context, zmq::socket_type::pull};
  zmq::socket_t control{context, zmq::socket_type::pair};
  zmq::socket_t controlSender{context, zmq::socket_type::pair};
  zmq::socket_t router{context, zmq::socket_type::router};
  std::vector<std::string> bound;
  std::optional<RenderWorker> worker;
  std::optional<ZapHandler> zap;
  std::thread io;
  std::promise<void> ioDone;
  std::atomic<bool> workerStopped{false};
  bool stopRequested = false;  // owner's thread

  // State of the I/O thread only.
  Outbox outbox{router,
                window,
                {[this](ReplyKind kind) {
                   if (kind == ReplyKind::Final || kind == ReplyKind::FinalError) ++served;
                   if (kind == ReplyKind::FinalError) ++errors;
                 },
                 [this](const std::string& peer) { onPeerGone(peer); }}};
  std::uint64_t served = 0, errors = 0;
  bool stopping = false;
  Clock::time_point flushDeadline;
};

Server::Impl::Impl(const Config& configIn) : config(configIn) {
  for (zmq::socket_t* socket : {&replies, &control, &controlSender}) {
    socket->set(zmq::sockopt::linger, 0);
  }
  replies.bind(kReplyEndpoint);
  control.bind(kControlEndpoint);
  controlSender.connect(kControlEndpoint);
  worker.emplace(context, config, RenderWorker::Shared{queue, scenes, window});
  spdlog::info("render thread ready: {} ({}, {})", worker->gl().renderer, worker->gl().version,
               worker->gl().platform);

  // Every option is set before bind: ZeroMQ applies most of them to connections made later.
  router.set(zmq::sockopt::linger, 1000);  // lowered to what the stop deadline leaves at close
  router.set(zmq::sockopt::router_mandatory, 1);
  router.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(config.maxMessageBytes));
  router.set(zmq::sockopt::heartbeat_ivl, static_cast<int>(kHeartbeatInterval.count()));
  router.set(zmq::sockopt::heartbeat_timeout, static_cast<int>(kHeartbeatTimeout.count()));
  // No heartbeat TTL: with one, a client whose libzmq stops reading (its receive queue full)
  // drops the connection itself, and loses the final reply waiting for it.
  router.set(zmq::sockopt::tcp_keepalive, 1);
  router.set(zmq::sockopt::tcp_keepalive_idle, 10);
  router.set(zmq::sockopt::tcp_keepalive_intvl, 2);
  router.set(zmq::sockopt::tcp_keepalive_cnt, 5);
  // Replies beyond this wait in the Outbox backlog (retried, bounded by the SendWindow) rather
  // than in ZeroMQ's queue, where a few large slices per client could pile up unseen.
  router.set(zmq::sockopt::sndhwm, 32);
  if (config.curve) {
    zap.emplace(context, std::string(kZapDomain), config.curve->allowedClients);
    router.set(zmq::sockopt::zap_domain, std::string(kZapDomain));
    const int enforce = 1;
    if (zmq_setsockopt(router.handle(), ZMQ_ZAP_ENFORCE_DOMAIN, &enforce, sizeof enforce) != 0) {
      throw zmq::error_t();
    }
    router.set(zmq::sockopt::curve_server, 1);
    router.set(zmq::sockopt::curve_secretkey, config.curve->server.secretKey);
  }
  for (const std::string& endpoint : config.endpoints) {
    refuseLiveIpcSocket(endpoint);
    try {
      router.bind(endpoint);
    } catch (const zmq::error_t& e) {
      throw std::runtime_error("cannot bind " + endpoint + ": " + e.what());
    }
    bound.push_back(router.get(zmq::sockopt::last_endpoint));
  }
  io = std::thread(&Impl::ioLoop, this);
}

Server::Impl::~Impl() {
  if (io.joinable()) io.join();
}

Server::Server(const Config& config) : impl_(std::make_unique<Impl>(config)) {}

Server::~Server() {
  if (!impl_->stopRequested) stop(Clock::now() + impl_->config.shutdownTimeout);
}

const std::vector<std::string>& Server::endpoints() const { return impl_->bound; }

bool Server::stop(Clock::time_point deadline) {
  impl_->stopRequested = true;
  const std::int64_t ticks = deadline.time_since_epoch().count();
  impl_->controlSender.send(zmq::buffer(&ticks, sizeof ticks), zmq::send_flags::none);
  const bool ioEnded = impl_->ioDone.get_future().wait_until(deadline) == std::future_status::ready;
  return ioEnded && impl_->workerStopped;
}

// ---- I/O thread ---------------------------------------------------------------------------

void Server::Impl::ioLoop() {
  try {
    while (!stopping || Clock::now() < flushDeadline) {
      pollOnce();
      if (stopping && workerStopped && outbox.waiting() == 0) break;
    }
    if (outbox.waiting() > 0) {
      spdlog::warn("stop deadline reached with {} replies undelivered", outbox.waiting());
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        flushDeadline + kCloseReserve - Clock::now());
    router.set(zmq::sockopt::linger, static_cast<int>(std::max<std::int64_t>(0, left.count())));
  } catch (const std::exception& e) {
    // Only a broken socket or context gets here (each message's handling catches its own
    // failures); a daemon that cannot serve should exit where its supervisor sees it.
    spdlog::critical("I/O thread failed: {}", e.what());
    spdlog::shutdown();
    std::_Exit(EXIT_FAILURE);
  }
  router.close();
  ioDone.set_value();
}

void Server::Impl::pollOnce() {
  zmq::pollitem_t items[] = {{control.handle(), 0, ZMQ_POLLIN, 0},
                             {replies.handle(), 0, ZMQ_POLLIN, 0},
                             {router.handle(), 0, ZMQ_POLLIN, 0}};
  std::chrono::milliseconds timeout =
      outbox.untilNextRetry().value_or(std::chrono::milliseconds(-1));
  if (stopping) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(flushDeadline - Clock::now());
    timeout = timeout.count() < 0 ? left : std::min(timeout, left);
    timeout = std::max(timeout, std::chrono::milliseconds(0));
  }
  zmq::poll(items, 3, timeout);
  if (items[0].revents & ZMQ_POLLIN) {
    zmq::message_t message;
    if (control.recv(message) && message.size() == sizeof(std::int64_t)) {
      std::int64_t ticks = 0;
      std::memcpy(&ticks, message.data(), sizeof ticks);
      beginStop(Clock::time_point(Clock::duration(ticks)));
    }
  }
  for (int i = 0; i < kBatch && (items[1].revents & ZMQ_POLLIN); ++i) {
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(replies, std::back_inserter(parts), zmq::recv_flags::dontwait)) break;
    onReply(std::move(parts));
  }
  for (int i = 0; i < kBatch && (items[2].revents & ZMQ_POLLIN); ++i) {
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(router, std::back_inserter(parts), zmq::recv_flags::dontwait)) break;
    try {
      onRequest(parts);
    } catch (const std::exception& e) {
      // A bug in handling one message must not take the daemon down; the message is logged.
      spdlog::error("failed to handle a message from client={}: {}",
                    parts.empty() ? "?" : peerName(parts[0].to_string_view()), e.what());
    }
  }
  outbox.retryDue();
}

void Server::Impl::beginStop(Clock::time_point deadline) {
  stopping = true;
  flushDeadline = deadline - kCloseReserve;
  const std::vector<Job> queued = queue.close();
  for (const Job& job : queued) {
    answerError(job.peer, job.id, protocol::messageType(job.request),
                stopError(StopReason::ShuttingDown), job.received);
  }
  spdlog::info("stopping: answered {} queued requests SHUTTING_DOWN, {} still running",
               queued.size(), queue.running());
}

void Server::Impl::onReply(std::vector<zmq::message_t> parts) {
  std::optional<Envelope> envelope = readEnvelope(std::move(parts));
  if (!envelope) {
    spdlog::error("dropped a malformed message from the render thread");
    return;
  }
  if (envelope->kind == ReplyKind::WorkerStopped) {
    workerStopped = true;
    return;
  }
  const std::uint64_t windowBytes = envelope->kind == ReplyKind::Progress ? envelope->bytes : 0;
  outbox.send(envelope->peer, envelope->kind, std::move(envelope->message), windowBytes);
}

void Server::Impl::onPeerGone(const std::string& peer) {
  // Its queued work is dropped unanswered (nobody to answer); the running job stops at its next
  // check and its final reply is dropped like this one.
  for (const Job& job : queue.dropPeer(peer)) {
    const protocol::ErrorInfo gone = stopError(StopReason::ClientGone);
    logRequest(protocol::messageType(job.request), job.id, job.peer, job.received, &gone);
  }
}

protocol::DecodedRequest Server::Impl::decode(const std::vector<zmq::message_t>& parts) const {
  // parts[0] is the identity; the EPV1 frames follow. A payload over the limit is refused from
  // its size alone, without copying it for the decoder.
  std::uint64_t payloadBytes = 0;
  for (std::size_t i = 3; i < parts.size(); ++i) payloadBytes += parts[i].size();
  const bool oversize = payloadBytes > config.limits.maxPayloadBytes;
  protocol::Frames frames;
  for (std::size_t i = 1; i < parts.size() && (!oversize || i < 3); ++i) {
    const auto* data = parts[i].data<std::uint8_t>();
    frames.emplace_back(data, data + parts[i].size());
  }
  protocol::DecodedRequest in = protocol::decodeRequest(frames, config.limits);
  if (oversize && in.id) {
    in.message.reset();
    in.error =
        protocol::tooLargeError("payload", payloadBytes, config.limits.maxPayloadBytes, "bytes");
  }
  return in;
}

void Server::Impl::onRequest(std::vector<zmq::message_t>& parts) {
  const Clock::time_point received = Clock::now();
  if (parts.size() < 2) return;  // the ROUTER always adds an identity; nothing to answer
  const std::string peer = parts[0].to_string();
  protocol::DecodedRequest in = decode(parts);
  if (!in.ok()) return answerError(peer, in.id, "request", in.error, received);
  const std::string& id = *in.id;
  const std::string_view type = protocol::messageType(*in.message);
  if (stopping) {
    return answerError(peer, id, type, stopError(StopReason::ShuttingDown), received);
  }
  // Whatever its type: a reply carrying the id would read as the running request's reply.
  if (queue.idInFlight(peer, id)) return answerDuplicate(peer, id, type, received);
  // A client that sends faster than it reads is told so instead of growing its backlog.
  if (outbox.waiting(peer) >= kBusyBacklog) {
    return answerError(peer, id, type,
                       protocol::makeError(ErrorCode::Busy,
                                           "this connection has " +
                                               std::to_string(outbox.waiting(peer)) +
                                               " replies it has not read; read them first"),
                       received);
  }
  std::visit(
      Overloaded{
          [&](const protocol::PingRequest&) {
            answer(peer, id, type,
                   protocol::PongReply{EPIVOL_VERSION, worker->gl().renderer, uptimeS()}, received);
          },
          [&](const protocol::StatsRequest&) {
            answer(peer, id, type,
                   protocol::StatsReply{queue.depth(), queue.running(), scenes.size(), served,
                                        errors, uptimeS()},
                   received);
          },
          [&](const protocol::CancelRequest& request) {
            cancel(peer, id, request.target, received);
          },
          [&](const protocol::RenderRequest& request) {
            // See RequestQueue::loadPending for why the queue is asked before the registry.
            if (!queue.loadPending(request.scene) && !scenes.contains(request.scene)) {
              return answerError(
                  peer, id, type,
                  protocol::makeError(ErrorCode::NotFound,
                                      "no scene named \"" + request.scene + "\" is loaded"),
                  received);
            }
            // Everything that can be known before `accepted` is checked before it.
            try {
              planRender(request, config, worker->limits());
            } catch (const RequestError& e) {
              return answerError(peer, id, type, e.info(), received);
            }
            enqueue(peer, id, request, {}, received);
          },
          [&](const auto& request) { enqueue(peer, id, request, std::move(in.payload), received); },
      },
      *in.message);
}

void Server::Impl::enqueue(const std::string& peer, const std::string& id,
                           protocol::Request request, protocol::Payload payload,
                           Clock::time_point received) {
  const auto* render = std::get_if<protocol::RenderRequest>(&request);
  const bool accepts = render != nullptr;  // only a render is acknowledged before its reply
  const int views = render ? render->rail.views : 0;
  const std::string type(protocol::messageType(request));
  Job job{peer, id, std::move(request), std::move(payload), received};
  switch (queue.push(job)) {
    case RequestQueue::PushResult::Queued:
      // Sent before anything the render thread sends for the job: both go through this thread,
      // and this one before the loop reads the render thread's socket again.
      if (accepts) {
        outbox.send(peer, ReplyKind::Progress,
                    toMessages(protocol::encodeReply(id, protocol::AcceptedReply{views})), 0);
      }
      return;
    case RequestQueue::PushResult::Full:
      return answerError(peer, id, type,
                         protocol::makeError(ErrorCode::Busy, "the request queue is full (" +
                                                                  std::to_string(config.maxQueue) +
                                                                  " waiting); retry later"),
                         received);
    case RequestQueue::PushResult::Closed:
      return answerError(peer, id, type, stopError(StopReason::ShuttingDown), received);
    case RequestQueue::PushResult::IdInUse:
      return answerDuplicate(peer, id, type, received);
  }
}

void Server::Impl::cancel(const std::string& peer, const std::string& id, const std::string& target,
                          Clock::time_point received) {
  RequestQueue::CancelResult result = queue.cancel(peer, target);
  switch (result.outcome) {
    case RequestQueue::CancelOutcome::NotFound:
      return answerError(peer, id, protocol::CancelRequest::kType,
                         protocol::makeError(ErrorCode::NotFound,
                                             "no request \"" + target +
                                                 "\" of this connection is queued or running"),
                         received);
    case RequestQueue::CancelOutcome::Dequeued: {
      const Job& job = *result.dequeued;
      answerError(peer, job.id, protocol::messageType(job.request),
                  stopError(StopReason::Cancelled), job.received);
      break;
    }
    case RequestQueue::CancelOutcome::Flagged:
      break;  // the render thread answers the target
  }
  answer(peer, id, protocol::CancelRequest::kType, protocol::CancelledReply{}, received);
}

void Server::Impl::answer(const std::string& peer, const std::string& id, std::string_view type,
                          const protocol::Reply& reply, Clock::time_point received) {
  outbox.send(peer, ReplyKind::Final, toMessages(protocol::encodeReply(id, reply)), 0);
  logRequest(type, id, peer, received, nullptr);
}

void Server::Impl::answerError(const std::string& peer, const std::optional<std::string>& id,
                               std::string_view type, const protocol::ErrorInfo& error,
                               Clock::time_point received) {
  outbox.send(peer, ReplyKind::FinalError, toMessages(protocol::encodeError(id, error)), 0);
  logRequest(type, id, peer, received, &error);
}

void Server::Impl::answerDuplicate(const std::string& peer, const std::string& id,
                                   std::string_view type, Clock::time_point received) {
  protocol::ErrorInfo error = protocol::makeError(
      ErrorCode::DuplicateId, "id \"" + id +
                                  "\" is in use by a request of this connection still in flight; "
                                  "this " + std::string(type) + " was not run");
  error.duplicateId = id;
  outbox.send(peer, ReplyKind::FinalError,
              toMessages(protocol::encodeError(std::nullopt, error)), 0);
  logRequest(type, id, peer, received, &error);
}

}  // namespace epivol::server
