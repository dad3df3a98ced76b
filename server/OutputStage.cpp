#include "OutputStage.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <zmq.hpp>

#include "RequestLog.h"
#include "epivol/ImageIO.h"

namespace epivol::server {
namespace {

Bytes encodeImage(const ImageF& image, protocol::ImageFormat format,
                  const std::optional<QuiltMetadata>& quilt) {
  switch (format) {
    case protocol::ImageFormat::Png:
      return encodePng(toSrgb8(image));
    case protocol::ImageFormat::Exr:
      // Z only when the request asked for depth (the image has it only then).
      return quilt ? encodeExr(image, true, *quilt) : encodeExr(image, true);
    case protocol::ImageFormat::Rgba8:
      return toSrgb8(image).rgba;
  }
  throw std::logic_error("unmapped image format");
}

std::string mib(std::uint64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return text;
}

}  // namespace

OutputStage::OutputStage(zmq::context_t& context, SendWindow& window, RequestQueue& queue,
                         std::uint64_t budgetBytes)
    : context_(context), window_(window), queue_(queue), budget_(budgetBytes) {
  thread_ = std::thread(&OutputStage::run, this);
}

OutputStage::~OutputStage() {
  {
    std::lock_guard lock(mutex_);
    closing_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

std::uint64_t OutputStage::imageBytes(const OutputItem& item) const {
  if (!item.image) return 0;
  return (item.image->rgba.size() + item.image->depth.size()) * sizeof(float);
}

// Encoded, a pixel is four bytes (PNG at most about that, RGBA8 exactly), eight as EXR halves,
// and four more with depth.
std::uint64_t OutputStage::wireBytes(const OutputItem& item) {
  if (!item.image) return 0;
  const std::uint64_t pixels = static_cast<std::uint64_t>(item.image->width) * item.image->height;
  return pixels * (item.format == protocol::ImageFormat::Exr ? 8 : 4) + (item.image->depth.empty() ? 0 : pixels * 4);
}

std::uint64_t OutputStage::waitingFor(const std::string& peer) {
  std::lock_guard lock(mutex_);
  const auto it = waiting_.find(peer);
  return it == waiting_.end() ? 0 : it->second;
}

void OutputStage::push(OutputItem item) {
  const std::uint64_t bytes = imageBytes(item);
  {
    std::unique_lock lock(mutex_);
    // The stop flag is set without notifying, hence the bounded waits.
    const bool small = item.lane == Lane::Small;
    const auto full = [&] {
      return small ? smallBytes_ + bytes > budget_ / 4 : queuedBytes_ + bytes > budget_;
    };
    while (count_ > 0 && full() && !(item.stop && item.stop->load() != StopReason::None)) {
      changed_.wait_for(lock, std::chrono::milliseconds(20));
    }
    queuedBytes_ += bytes;
    if (small) smallBytes_ += bytes;
    if (item.kind == ReplyKind::WorkerStopped) {
      stopped_ = std::move(item);
    } else {
      if (const std::uint64_t wire = wireBytes(item)) waiting_[item.peer] += wire;
      std::deque<OutputItem>& queue = items_[item.peer];
      if (queue.empty() && !served_.contains(item.peer)) {
        double least = 0;
        bool any = false;
        for (const auto& [peer, pixels] : served_) {
          least = any ? std::min(least, pixels) : pixels;
          any = true;
        }
        served_[item.peer] = least;
      }
      queue.push_back(std::move(item));
      ++count_;
    }
  }
  changed_.notify_all();
}

void OutputStage::run() {
  ReplyChannel channel(context_);
  while (true) {
    OutputItem item;
    {
      std::unique_lock lock(mutex_);
      changed_.wait(lock, [&] { return closing_ || count_ > 0 || stopped_; });
      if (count_ > 0) {
        auto queue = items_.begin();
        for (auto it = items_.begin(); it != items_.end(); ++it) {
          if (served_[it->first] < served_[queue->first]) queue = it;
        }
        item = std::move(queue->second.front());
        queue->second.pop_front();
        --count_;
        // A final reply costs like a small message, so a client's turn always advances.
        served_[queue->first] +=
            1.0 + (item.image ? static_cast<double>(item.image->width) * item.image->height : 0.0);
        if (queue->second.empty()) items_.erase(queue);
        // Idle: nobody is owed anything in the next busy period.
        if (count_ == 0) served_.clear();
      } else if (stopped_) {
        item = std::move(*stopped_);
        stopped_.reset();
      } else {
        break;  // closing, and everything is sent
      }
    }
    const std::uint64_t bytes = imageBytes(item), wire = wireBytes(item);  // handle() drops the image
    bool send = false;
    try {
      send = handle(item);
    } catch (const std::exception& e) {
      // An image that cannot be encoded (out of memory): the request ends INTERNAL.
      spdlog::error("output of request id=\"{}\" client={} failed: {}", item.id,
                    peerName(item.peer), e.what());
      overflowed_[{item.peer, item.id}] = Overflow{-1, 0, e.what()};
      if (item.stop) {
        StopReason none = StopReason::None;
        item.stop->compare_exchange_strong(none, StopReason::OutputFailed);
      }
    }
    {
      std::lock_guard lock(mutex_);
      queuedBytes_ -= bytes;
      if (item.lane == Lane::Small) smallBytes_ -= bytes;
      // After the window has taken it (or the request ended): counted twice meanwhile, never
      // not at all.
      if (wire > 0) {
        auto it = waiting_.find(item.peer);
        if (it != waiting_.end() && (it->second -= std::min(it->second, wire)) == 0) waiting_.erase(it);
      }
    }
    changed_.notify_all();
    if (item.kind == ReplyKind::WorkerStopped) {
      channel.send({}, ReplyKind::WorkerStopped, {});
      continue;
    }
    if (!send) continue;
    if (item.kind == ReplyKind::Progress) {
      channel.send(item.peer, item.kind, std::move(item.frames));
      continue;
    }
    // Released before the send: a client may reuse the id as soon as it reads the final reply,
    // and its next request can reach the I/O thread before this thread runs again (seen under
    // load as a spurious DUPLICATE_ID). Only a client that reuses an id before its final reply
    // arrived could slip in between, and such a client breaks the protocol anyway.
    queue_.releaseId(item.peer, item.id);
    channel.send(item.peer, item.kind, std::move(item.frames));
    logRequest(item.type, item.id, item.peer, item.received, item.error ? &*item.error : nullptr,
               item.detail);
  }
}

bool OutputStage::handle(OutputItem& item) {
  const auto key = std::make_pair(item.peer, item.id);
  if (item.kind == ReplyKind::WorkerStopped) return false;
  if (item.kind != ReplyKind::Progress) {
    // The final reply: replaced when the client's window overflowed, so it says what was lost.
    if (const auto it = overflowed_.find(key); it != overflowed_.end()) {
      const Overflow& o = it->second;
      if (o.sent < 0) {
        item.error = protocol::makeError(protocol::ErrorCode::Internal,
                                         "encoding the reply failed: " + o.failure);
      } else {
        item.error = protocol::makeError(
          protocol::ErrorCode::Cancelled,
          "cancelled: the client's reply queue was full (" + mib(o.unread) +
              " unread, limit " + mib(window_.capacity()) + "); " + std::to_string(o.sent) +
              " of " + std::to_string(item.messages) +
              " slice/quilt messages were sent, the rest were dropped");
      }
      item.kind = ReplyKind::FinalError;
      item.frames = protocol::encodeError(item.id, *item.error);
      overflowed_.erase(it);
    }
    sent_.erase(key);
    return true;
  }
  if (overflowed_.count(key) != 0) return false;
  // A stopped job ends with its stop error; encoding more for it is wasted.
  if (item.stop && item.stop->load() != StopReason::None) return false;
  protocol::Frames frames =
      item.header ? protocol::encodeReply(item.id, *item.header, encodeImage(*item.image, item.format, item.quilt))
                  : std::move(item.frames);
  item.image.reset();
  const std::uint64_t bytes = frameBytes(frames);
  const std::optional<std::uint64_t> refused = window_.tryAcquire(item.peer, bytes);
  if (refused) {
    overflowed_[key] = Overflow{sent_[key], *refused};
    if (item.stop) {
      StopReason none = StopReason::None;
      item.stop->compare_exchange_strong(none, StopReason::ReplyQueueFull);
    }
    spdlog::info("client={} reads too slowly: {} unread; ending request id=\"{}\"",
                 peerName(item.peer), mib(*refused), item.id);
    return false;
  }
  ++sent_[key];
  item.frames = std::move(frames);
  return true;
}

}  // namespace epivol::server
