#pragma once
// The render thread: the only thread with a GL context (it owns the Renderer). It takes jobs
// from the RequestQueue one at a time, runs them, encodes images and pushes every reply through
// the OutputStage (whose encoder thread encodes them and passes them on); it never touches the
// ROUTER and never waits for a client. Stop checks sit between views and messages, so a cancel,
// a vanished client, a full reply queue or shutdown takes effect after the frame being rendered.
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

  RequestQueue& queue_;
  ContextInfo gl_;
  RenderLimits limits_;
  std::thread thread_;
};

}  // namespace epivol::server
