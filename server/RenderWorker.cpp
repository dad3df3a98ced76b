#include "RenderWorker.h"

#include <malloc.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <optional>

#include "OutputStage.h"
#include "RenderPlan.h"
#include "ReplyChannel.h"
#include "RequestError.h"
#include "RequestLog.h"
#include "SceneFraming.h"
#include "SceneSource.h"
#include "epivol/ImageIO.h"
#include "epivol/Quilt.h"

namespace epivol::server {
namespace {

using Clock = std::chrono::steady_clock;
using protocol::ErrorCode;

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// A frame whose buffers are larger than this is not kept for the next request: the daemon
// returns to its idle footprint instead of holding a 4096^2 x 8 volume for ever.
constexpr std::uint64_t kKeepFrameBytes = 256ull << 20;
// Float images that may wait for the encoder before the render thread waits for it.
constexpr std::uint64_t kEncoderBudgetBytes = 256ull << 20;

void throwIfStopped(const Job& job) {
  if (const StopReason reason = job.stop->load(); reason != StopReason::None) {
    throw RequestError(stopError(reason));
  }
}

// Runs jobs on the render thread; one instance lives as long as the thread.
class JobRunner {
 public:
  JobRunner(Renderer& renderer, OutputStage& output, const Config& config,
            RenderWorker::Shared shared)
      : renderer_(renderer), output_(output), config_(config), shared_(shared) {}

  void run(Job& job) {
    std::string detail;
    std::optional<protocol::ErrorInfo> error;
    protocol::Frames reply;
    try {
      std::visit(
          [&](const auto& request) { reply = encodeReply(job.id, execute(job, request, detail)); },
          job.request);
    } catch (const RequestError& e) {
      error = e.info();
    } catch (const Error& e) {
      error = rendererError(e);
    } catch (const std::bad_alloc&) {
      error = protocol::makeError(ErrorCode::Internal, "out of memory");
    } catch (const std::exception& e) {
      error = protocol::makeError(ErrorCode::Internal, e.what());
    }
    if (error) reply = protocol::encodeError(job.id, *error);
    shared_.queue.finishRunning();
    OutputItem final;
    final.peer = job.peer;
    final.id = job.id;
    final.stop = job.stop;
    final.kind = error ? ReplyKind::FinalError : ReplyKind::Final;
    final.frames = std::move(reply);
    final.type = std::string(protocol::messageType(job.request));
    final.detail = std::move(detail);
    final.received = job.received;
    final.error = error;
    if (const auto* render = std::get_if<protocol::RenderRequest>(&job.request)) {
      final.messages = render->output.kind == protocol::OutputKind::Slices ? render->rail.views : 1;
    }
    output_.push(std::move(final));
    if (releaseAfter_) {
      releaseAfter_ = false;
      last_.reset();
      if (!shared_.scenes.dropFrame(renderer_)) renderer_.releaseFrameMemory();
      malloc_trim(0);
    }
  }

 private:
  protocol::Reply execute(Job& job, const protocol::LoadSceneRequest& request,
                          std::string& detail) {
    const SceneSource source = resolveSceneSource(request, job.payload, config_.sceneRoot);
    const auto forgetFrameIfDropped = [&] {
      if (!shared_.scenes.frameKept()) last_.reset();
    };
    const std::string loaded = shared_.scenes.sourceOf(request.name);
    if (loaded == source.key) {
      // The same load again, e.g. a client retrying after a lost reply: nothing to do.
      detail = "\"" + request.name + "\" was already loaded";
      return protocol::SceneLoadedReply{shared_.scenes.use(request.name).info};
    }
    if (!loaded.empty()) {
      throw RequestError(ErrorCode::BadRequest, "a different scene is already loaded as \"" +
                                                    request.name + "\"; unload it first");
    }
    const SceneData scene = source.load();
    throwIfStopped(job);
    const protocol::SceneInfo info = shared_.scenes.add(renderer_, request.name, source.key, scene,
                                                        shared_.queue.scenesNeeded());
    forgetFrameIfDropped();
    detail = "\"" + info.name + "\" " + std::to_string(info.triangles) + " triangles " +
             std::to_string(info.gpuBytes) + " bytes";
    return protocol::SceneLoadedReply{info};
  }

  protocol::Reply execute(Job&, const protocol::UnloadSceneRequest& request, std::string&) {
    if (!shared_.scenes.remove(renderer_, request.name)) {
      throw RequestError(ErrorCode::NotFound, "no scene named \"" + request.name + "\" is loaded");
    }
    return protocol::SceneUnloadedReply{};
  }

  protocol::Reply execute(Job&, const protocol::ListScenesRequest&, std::string&) {
    return protocol::ScenesReply{shared_.scenes.list()};
  }

  // ping, stats and cancel are answered by the I/O thread and never queued.
  template <class Immediate>
  protocol::Reply execute(Job&, const Immediate&, std::string&) {
    throw RequestError(ErrorCode::Internal,
                       std::string(Immediate::kType) + " reached the render thread");
  }

  protocol::Reply execute(Job& job, const protocol::RenderRequest& request, std::string& detail) {
    const auto start = Clock::now();
    const RenderPlan plan = planRender(request, config_, renderer_.limits());
    const ResidentScene scene = shared_.scenes.use(request.scene);
    const CameraRail rail(
        railFor(request.rail, scene.bounds, protocol::viewAspect(request), scene.viewHint));
    throwIfStopped(job);

    releaseAfter_ = plan.frame.gpuBytes > kKeepFrameBytes || plan.hostBytes > kKeepFrameBytes;
    // The last frame again (same scene residency, rail and renderer options; only refocus, the
    // output kind or layout differ): read it back without rendering.
    const LastFrame key{scene.id, rail.params(), plan.options};
    const bool reuse = last_ && same(*last_, key) && shared_.scenes.frameKept();
    FrameStats frame;
    if (!reuse) {
      last_.reset();  // a failed render leaves no frame to reuse
      frame = renderer_.renderFrame(scene.id, rail, plan.options);
    }
    const auto outputStart = Clock::now();
    const protocol::ImageFormat format = request.output.format;
    const int messages = plan.quilt || plan.native ? 1 : rail.views();
    if (plan.quilt) {
      throwIfStopped(job);
      const QuiltLayout& quilt = *plan.quilt;
      sendProgress(job,
                   protocol::QuiltReply{quilt.cols, quilt.rows, quilt.aspect, format, quilt.suffix()},
                   renderer_.readQuilt(quilt, plan.read), format, messages, quiltMetadata(quilt));
    } else if (plan.native) {
      throwIfStopped(job);
      sendProgress(job, protocol::NativeReply{plan.native->screenW, plan.native->screenH, format},
                   renderer_.readNative(*plan.native, plan.read), format, messages);
    } else {
      for (int view = 0; view < rail.views(); ++view) {
        throwIfStopped(job);
        sendProgress(job, protocol::SliceReply{view, request.width, request.height, format},
                     renderer_.readView(view, plan.read), format, messages);
      }
    }
    throwIfStopped(job);
    if (releaseAfter_) {
      last_.reset();  // run() releases the frame memory after this request
    } else if (shared_.scenes.keepFrame(plan.frame.gpuBytes)) {
      last_ = key;
    } else {
      last_.reset();  // it does not fit the budget beside the scenes: not kept
      releaseAfter_ = true;
    }
    protocol::DoneReply done{rail.views(), msSince(start), frame.stagesMs};
    // Readback (encoding runs beside it, on the encoder thread) is server time the client waits
    // for too; the renderer never names a stage "output", so the name stays unique.
    done.stagesMs.emplace_back("output", msSince(outputStart));
    detail = std::to_string(rail.views()) + " views " + std::to_string(request.width) + "x" +
             std::to_string(request.height) + " " + std::string(wireName(request.pipeline)) + " " +
             std::string(wireName(request.output.kind)) + " " + std::string(wireName(format)) +
             (reuse ? " (last frame reused, not rendered)" : "");
    return done;
  }

  // Slices and quilts go to the encoder; the render thread goes on with the next view.
  void sendProgress(Job& job, const protocol::Reply& reply, ImageF image,
                    protocol::ImageFormat format, int messages,
                    std::optional<QuiltMetadata> quilt = std::nullopt) {
    OutputItem item;
    item.peer = job.peer;
    item.id = job.id;
    item.stop = job.stop;
    item.kind = ReplyKind::Progress;
    item.header = reply;
    item.image = std::move(image);
    item.format = format;
    item.quilt = std::move(quilt);
    item.messages = messages;
    output_.push(std::move(item));
  }

  // What the volume the renderer holds was rendered from; a render with the same key reads it
  // again instead of rendering (refocus and the output are read options, not part of the key).
  struct LastFrame {
    Renderer::SceneId scene = 0;  // unique per residency: a reloaded scene never matches
    RailParams rail;
    RenderOptions options;
  };
  // Field by field, so that every option that changes the volume takes part; a new
  // RenderOptions or RailParams field must be added here (or the frame would be reused wrongly).
  static bool same(const LastFrame& a, const LastFrame& b) {
    const RailParams& p = a.rail;
    const RailParams& q = b.rail;
    const RenderOptions& o = a.options;
    const RenderOptions& r = b.options;
    return a.scene == b.scene && p.center == q.center && p.target == q.target && p.up == q.up &&
           p.views == q.views && p.baseline == q.baseline && p.fovDeg == q.fovDeg &&
           p.aspect == q.aspect && p.nearPlane == q.nearPlane && p.farPlane == q.farPlane &&
           p.focus == q.focus && o.pipeline == r.pipeline && o.width == r.width &&
           o.height == r.height && o.ssao == r.ssao && o.specular == r.specular &&
           o.depth == r.depth && o.maxLayers == r.maxLayers && o.depthOffset == r.depthOffset &&
           o.layerReduction == r.layerReduction && o.coalesce == r.coalesce &&
           o.interpolator == r.interpolator && o.acquisition == r.acquisition &&
           o.fragmentBudget == r.fragmentBudget && o.visibility == r.visibility;
  }

  Renderer& renderer_;
  OutputStage& output_;
  bool releaseAfter_ = false;
  std::optional<LastFrame> last_;
  const Config& config_;
  RenderWorker::Shared shared_;
};

}  // namespace

RenderWorker::RenderWorker(zmq::context_t& context, const Config& config, Shared shared)
    : queue_(shared.queue) {
  std::promise<Ready> ready;
  std::future<Ready> info = ready.get_future();
  thread_ = std::thread(&RenderWorker::run, this, std::ref(context), std::cref(config), shared,
                        std::move(ready));
  try {
    const Ready got = info.get();
    gl_ = got.info;
    limits_ = got.limits;
  } catch (...) {
    thread_.join();
    throw;
  }
}

RenderWorker::~RenderWorker() {
  queue_.close();
  thread_.join();
}

void RenderWorker::run(zmq::context_t& context, const Config& config, Shared shared,
                       std::promise<Ready> ready) {
  std::optional<Renderer> renderer;
  try {
    renderer.emplace();
  } catch (...) {
    ready.set_exception(std::current_exception());
    return;
  }
  ready.set_value({renderer->info(), renderer->limits()});
  OutputStage output(context, shared.window, shared.queue, kEncoderBudgetBytes);
  JobRunner runner(*renderer, output, config, shared);
  // A client with more than half its window unread gets nothing new rendered until it reads:
  // its next render could only overflow the window (and end CANCELLED) after costing a frame.
  const RequestQueue::Paused paused = [&window = shared.window](const std::string& peer) {
    return window.pending(peer) > window.capacity() / 2;
  };
  while (std::optional<Job> job = shared.queue.pop(paused)) {
    spdlog::debug("render thread: starts {} id=\"{}\" client={} after {:.1f} ms queued",
                  protocol::messageType(job->request), job->id, peerName(job->peer),
                  msSince(job->received));
    runner.run(*job);
  }
  shared.scenes.clear(*renderer);
  // The encoder sends it after everything queued before it.
  output.push(OutputItem{.kind = ReplyKind::WorkerStopped});
}

}  // namespace epivol::server
