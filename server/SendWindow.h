#pragma once
// Flow control between the render thread and the I/O thread, per client connection: the bytes
// of slices and quilts produced for a client but not yet handed to ZeroMQ. The render thread
// waits while a client's window is full, so a client that reads slowly slows its own render
// instead of filling the daemon's memory; other clients' windows are unaffected.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

#include "RequestQueue.h"

namespace epivol::server {

class SendWindow {
 public:
  explicit SendWindow(std::uint64_t capacityBytes) : capacity_(capacityBytes) {}

  enum class Wait { Granted, Stopped, Stalled };
  // Render thread: waits until `bytes` fit the peer's window (a message larger than the window
  // is let through when the window is empty), the job's stop flag is set, or the peer took
  // nothing for stallTimeout.
  Wait acquire(const std::string& peer, std::uint64_t bytes, const StopFlag& stop,
               std::chrono::milliseconds stallTimeout);
  // I/O thread: bytes handed to ZeroMQ, or dropped because the peer is gone.
  void release(const std::string& peer, std::uint64_t bytes);

 private:
  struct Peer {
    std::uint64_t pending = 0;
    std::chrono::steady_clock::time_point lastRelease;
  };

  std::mutex mutex_;
  std::condition_variable released_;
  std::map<std::string, Peer> peers_;  // only peers with pending bytes
  std::uint64_t capacity_;
};

}  // namespace epivol::server
