#pragma once
// Flow control per client connection: the bytes of slices and quilts encoded for a client but
// not yet handed to ZeroMQ (they wait in the Outbox backlog while the client does not read).
// The encoder asks before it passes a message on and never waits: a message that does not fit
// ends its request (see OutputStage), so a client that reads slowly or not at all only loses
// its own request, and the daemon's memory for unread replies stays bounded by the windows.
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace epivol::server {

class SendWindow {
 public:
  // capacityBytes per client; totalBytes over all clients.
  SendWindow(std::uint64_t capacityBytes, std::uint64_t totalBytes)
      : capacity_(capacityBytes), total_(totalBytes) {}

  // Encoder: takes `bytes` in the peer's window, or returns the bytes already waiting for it
  // when they do not fit (its window, or the total, would overflow). A message larger than the
  // window is let through when the peer has nothing waiting.
  std::optional<std::uint64_t> tryAcquire(const std::string& peer, std::uint64_t bytes);
  // I/O thread: bytes handed to ZeroMQ, or dropped because the peer is gone.
  void release(const std::string& peer, std::uint64_t bytes);

  std::uint64_t capacity() const { return capacity_; }
  std::uint64_t pending(const std::string& peer) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::uint64_t> peers_;  // only peers with pending bytes
  std::uint64_t used_ = 0;
  const std::uint64_t capacity_, total_;
};

}  // namespace epivol::server
