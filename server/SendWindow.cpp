#include "SendWindow.h"

namespace epivol::server {

SendWindow::Wait SendWindow::acquire(const std::string& peer, std::uint64_t bytes,
                                     const StopFlag& stop, std::chrono::milliseconds stallTimeout) {
  // The stop flag is set without notifying this condition variable, hence the short waits.
  constexpr std::chrono::milliseconds kPoll{20};
  std::unique_lock lock(mutex_);
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    const auto it = peers_.find(peer);
    if (it == peers_.end() || it->second.pending + bytes <= capacity_) break;
    if (stop.load() != StopReason::None) return Wait::Stopped;
    const auto now = std::chrono::steady_clock::now();
    if (now - std::max(start, it->second.lastRelease) > stallTimeout) return Wait::Stalled;
    released_.wait_for(lock, kPoll);
  }
  Peer& entry = peers_[peer];
  if (entry.pending == 0) entry.lastRelease = std::chrono::steady_clock::now();
  entry.pending += bytes;
  return Wait::Granted;
}

void SendWindow::release(const std::string& peer, std::uint64_t bytes) {
  {
    std::lock_guard lock(mutex_);
    const auto it = peers_.find(peer);
    if (it == peers_.end()) return;
    it->second.pending -= std::min(bytes, it->second.pending);
    it->second.lastRelease = std::chrono::steady_clock::now();
    if (it->second.pending == 0) peers_.erase(it);
  }
  released_.notify_all();
}

}  // namespace epivol::server
