#include "SendWindow.h"

#include <algorithm>

namespace epivol::server {

std::optional<std::uint64_t> SendWindow::tryAcquire(const std::string& peer, std::uint64_t bytes) {
  std::lock_guard lock(mutex_);
  const auto it = peers_.find(peer);
  const std::uint64_t pending = it == peers_.end() ? 0 : it->second;
  if (pending > 0 && (pending + bytes > capacity_ || used_ + bytes > total_)) return pending;
  peers_[peer] = pending + bytes;
  used_ += bytes;
  return std::nullopt;
}

void SendWindow::release(const std::string& peer, std::uint64_t bytes) {
  std::lock_guard lock(mutex_);
  const auto it = peers_.find(peer);
  if (it == peers_.end()) return;
  const std::uint64_t freed = std::min(bytes, it->second);
  it->second -= freed;
  used_ -= std::min(freed, used_);
  if (it->second == 0) peers_.erase(it);
}

std::uint64_t SendWindow::pending(const std::string& peer) const {
  std::lock_guard lock(mutex_);
  const auto it = peers_.find(peer);
  return it == peers_.end() ? 0 : it->second;
}

}  // namespace epivol::server
