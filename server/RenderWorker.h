#pragma once
// The render threads: the only threads with a GL context (each owns a Renderer). The main one
// runs every kind of job; the small lane, with a second context of its own, runs only small
// jobs (isSmallJob: a render of at most kSmallRenderPixels, list_scenes), so a small render
// does not wait for the frame the main thread is in (a frame cannot be interrupted: 0.6 s for
// a 48-view 420x560 stream alone, 2 s and more under load). The small lane renders from its own
// copy of each scene (uploaded from the host data the load kept, then freed), so a scene
// costs its GPU bytes twice; scenes over 256 MiB get no copy and their small renders take
// the main thread. Both share the machine (on llvmpipe even the rasterizer threads), so while
// the small lane runs a job the main thread waits between the stages of its frame and between
// the views it reads back, at most 1 s per small job. Each thread takes jobs from the
// RequestQueue one at a time, runs them, and
// pushes every reply through the one OutputStage (whose encoder thread encodes them and passes
// them on); neither touches the ROUTER or waits for a client. Stop checks sit between views and
// messages, so a cancel, a vanished client, a full reply queue or shutdown takes effect after
// the frame being rendered.
#include <future>
#include <thread>

#include "Config.h"
#include "RequestQueue.h"
#include "SceneRegistry.h"
#include "SendWindow.h"
#include "epivol/Renderer.h"

namespace zmq {
class context_t;
}

namespace epivol::server {

class OutputStage;
class SmallLaneActivity;

class RenderWorker {
 public:
  struct Shared {
    RequestQueue& queue;
    SceneRegistry& scenes;
    SendWindow& window;
  };

  // Starts the thread and waits until its GL context exists; rethrows the context's failure.
  RenderWorker(zmq::context_t& context, const Config& config, Shared shared);
  // Closes the queue (if the server's stop has not) and joins the thread, which ends once the
  // running job is done.
  ~RenderWorker();
  RenderWorker(const RenderWorker&) = delete;
  RenderWorker& operator=(const RenderWorker&) = delete;

  const ContextInfo& gl() const { return gl_; }
  // The context's limits, read once at start: the I/O thread plans renders with them.
  const RenderLimits& limits() const { return limits_; }

 private:
  struct Ready {
    ContextInfo info;
    RenderLimits limits;
  };
  void run(zmq::context_t& context, const Config& config, Shared shared,
           std::promise<Ready> ready);
  void runSmallLane(const Config& config, Shared shared, OutputStage& output,
                    SmallLaneActivity& activity, std::promise<bool> ready);
  static RequestQueue::PopOptions popOptions(Shared shared, OutputStage& output, Lane lane, bool smallLane);
  static void logStart(const Job& job, Lane lane);

  RequestQueue& queue_;
  bool smallLaneUp_ = false;  // set before the daemon takes requests
  ContextInfo gl_;
  RenderLimits limits_;
  std::thread thread_;
};

}  // namespace epivol::server
