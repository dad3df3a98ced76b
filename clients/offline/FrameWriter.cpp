#include "FrameWriter.h"

#include <chrono>
#include <utility>

#include "epivol/ImageIO.h"

namespace epivol::seq {

FrameWriter::FrameWriter() : thread_([this] { run(); }) {}

FrameWriter::~FrameWriter() {
  {
    std::unique_lock lock(mutex_);
    waitIdle(lock);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void FrameWriter::waitIdle(std::unique_lock<std::mutex>& lock) {
  cv_.wait(lock, [this] { return !busy_; });
}

void FrameWriter::submit(std::vector<Item> items) {
  std::unique_lock lock(mutex_);
  waitIdle(lock);
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  pending_ = std::move(items);
  busy_ = true;
  lock.unlock();
  cv_.notify_all();
}

void FrameWriter::finish() {
  std::unique_lock lock(mutex_);
  waitIdle(lock);
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

std::vector<double> FrameWriter::writeMs() const {
  std::lock_guard lock(mutex_);
  return writeMs_;
}

void FrameWriter::run() {
  std::unique_lock lock(mutex_);
  for (;;) {
    cv_.wait(lock, [this] { return busy_ || stop_; });
    if (!busy_) return;  // stop_ with nothing pending
    std::vector<Item> items = std::move(pending_);
    lock.unlock();
    const auto t0 = std::chrono::steady_clock::now();
    std::exception_ptr error;
    try {
      for (const Item& item : items) {
        if (item.quilt) writeQuilt(item.path, item.image, *item.quilt, item.depth);
        else writeImage(item.path, item.image, item.depth);
      }
    } catch (...) {
      error = std::current_exception();
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    lock.lock();
    if (error && !error_) error_ = error;
    writeMs_.push_back(ms);
    busy_ = false;
    cv_.notify_all();
  }
}

}  // namespace epivol::seq
