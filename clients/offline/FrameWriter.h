#pragma once
// Writes a sequence's frames on a worker thread while the next frame renders: the GL readback
// stays on the render thread, the sRGB conversion, PNG/EXR encoding and atomic write move off
// it. On this machine a default quilt's encode and write take about 3.5x its render, so this is
// where a sequence's time goes. At most one frame is in flight (memory stays two frames'
// images); a failed write is rethrown by the next submit() or by finish().
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "epivol/Image.h"
#include "epivol/QuiltMetadata.h"

namespace epivol::seq {

class FrameWriter {
 public:
  struct Item {
    std::filesystem::path path;
    ImageF image;
    bool depth = false;  // EXR: keep Z
    std::optional<QuiltMetadata> quilt;  // a quilt: its sidecar and EXR attributes too
  };

  FrameWriter();
  ~FrameWriter();  // finishes the frame in flight (errors are dropped: finish() reports them)
  FrameWriter(const FrameWriter&) = delete;
  FrameWriter& operator=(const FrameWriter&) = delete;

  // Waits until the previous frame is written, then hands this one to the worker.
  void submit(std::vector<Item> items);
  // Waits until everything submitted is written.
  void finish();
  // Encode + write time of every frame written so far, in ms.
  std::vector<double> writeMs() const;

 private:
  void run();
  void waitIdle(std::unique_lock<std::mutex>& lock);

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Item> pending_;
  bool busy_ = false, stop_ = false;
  std::exception_ptr error_;
  std::vector<double> writeMs_;
  std::thread thread_;
};

}  // namespace epivol::seq
