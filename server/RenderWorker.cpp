#include "RenderWorker.h"

#include <malloc.h>
#include <spdlog/spdlog.h>

#include <condition_variable>
#include <mutex>
#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <set>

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

// While the small lane runs a job, the main thread waits between the stages of its frame and
// between the views it reads back (the renderer's stages end with the rasterizer drained on
// llvmpipe), so the small render has the cores and the driver to itself: llvmpipe's two
// rasterizer threads serve both contexts from one queue, and beside a 48-view stream's frame a
// 4-view 420x560 render took 3-4.5 times as long as alone. The main thread waits at most this
// long for one small job; a longer one shares the machine with it.
constexpr std::chrono::milliseconds kMaxYield{1000};

void throwIfStopped(const Job& job) {
  if (const StopReason reason = job.stop->load(); reason != StopReason::None) {
    throw RequestError(stopError(reason));
  }
}

// Scenes larger than this are not copied to the small lane: their small renders wait for the
// main thread. The copy is the small lane's context's own (a second upload, not counted in
// --gpu-budget), so this bounds what it can add.
constexpr std::uint64_t kSmallLaneSceneBytes = 256ull << 20;
// How often an idle small lane uploads newly loaded scenes and frees unloaded ones.
constexpr std::chrono::milliseconds kSmallLaneTidy{100};

// The small lane's own copies of the resident scenes, by the main renderer's id (unique per
// residency). Small lane thread only.
class SceneCopies {
 public:
  SceneCopies(Renderer& renderer, SceneRegistry& scenes) : renderer_(renderer), scenes_(scenes) {}

  // Uploads the scenes loaded since the last call, releases those no longer resident, and the
  // kept frame when a load dropped it to make room.
  void sync() {
    if (scenes_.takeFrameDrop()) renderer_.releaseFrameMemory();
    const std::set<Renderer::SceneId> resident = scenes_.residentIds();
    for (auto it = copies_.begin(); it != copies_.end();) {
      if (resident.contains(it->first)) {
        ++it;
      } else {
        renderer_.release(it->second);
        it = copies_.erase(it);
      }
    }
    for (auto& [id, data] : scenes_.takeHostCopies()) {
      if (!resident.contains(id) || copies_.contains(id)) continue;
      try {
        copies_.emplace(id, renderer_.makeResident(*data));
      } catch (const std::exception& e) {
        // Its small renders go to the main thread, which has the scene.
        spdlog::error("the small lane could not copy a scene ({}); the main thread renders it", e.what());
        scenes_.leaveSmallLane(id);
      }
    }
  }
  Renderer::SceneId operator()(const ResidentScene& scene) {
    sync();
    const auto it = copies_.find(scene.id);
    // The lane takes only scenes it has a copy of (SceneRegistry::onSmallLane).
    if (it == copies_.end())
      throw RequestError(ErrorCode::Internal, "the small lane has no copy of \"" + scene.info.name + "\"");
    return it->second;
  }
  void clear() {
    for (const auto& [id, copy] : copies_) renderer_.release(copy);
    copies_.clear();
  }

 private:
  Renderer& renderer_;
  SceneRegistry& scenes_;
  std::map<Renderer::SceneId, Renderer::SceneId> copies_;
};

// Runs jobs on one render thread; one instance lives as long as the thread.
class JobRunner {
 public:
  // `local` maps a resident scene to this thread's renderer's id for it.
  using LocalScene = std::function<Renderer::SceneId(const ResidentScene&)>;
  // `smallLane`: whether loads offer their scenes to the small lane (main thread only).
  // `yield`: called between the views it reads back (the main thread steps aside there).
  JobRunner(Renderer& renderer, OutputStage& output, const Config& config,
            RenderWorker::Shared shared, Lane lane, LocalScene local = {}, bool smallLane = false,
            std::function<void()> yield = {})
      : renderer_(renderer), output_(output), config_(config), shared_(shared), lane_(lane),
        local_(std::move(local)), smallLane_(smallLane), yield_(std::move(yield)) {}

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
    shared_.queue.finishRunning(lane_);
    OutputItem final;
    final.lane = lane_;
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
    shared_.queue.handedOn(lane_);
    if (releaseAfter_) {
      releaseAfter_ = false;
      last_.reset();
      if (!shared_.scenes.dropFrame(lane_, renderer_)) renderer_.releaseFrameMemory();
      malloc_trim(0);
    }
  }

 private:
  protocol::Reply execute(Job& job, const protocol::LoadSceneRequest& request,
                          std::string& detail) {
    const SceneSource source = resolveSceneSource(request, job.payload, config_.sceneRoot);
    const auto forgetFrameIfDropped = [&] {
      if (!shared_.scenes.frameKept(lane_)) last_.reset();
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
    const auto scene = std::make_shared<const SceneData>(source.load());
    throwIfStopped(job);
    const protocol::SceneInfo info = shared_.scenes.add(renderer_, request.name, source.key, *scene,
                                                        shared_.queue.scenesNeeded());
    forgetFrameIfDropped();
    if (smallLane_) shared_.scenes.offerToSmallLane(request.name, scene, kSmallLaneSceneBytes);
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
    const Renderer::SceneId local = local_ ? local_(scene) : scene.id;

    // The last frame again (same scene residency, rail and renderer options; only refocus, the
    // output kind or layout differ): read it back without rendering. Each lane keeps its own.
    const LastFrame key{scene.id, rail.params(), plan.options};
    const bool reuse = last_ && same(*last_, key) && shared_.scenes.frameKept(lane_);
    FrameStats frame;
    if (!reuse) {
      last_.reset();  // a failed render leaves no frame to reuse
      frame = renderer_.renderFrame(local, rail, plan.options);
    }
    const auto outputStart = Clock::now();
    const protocol::ImageFormat format = request.output.format;
    const int messages = plan.quilt || plan.native ? 1 : rail.views();
    if (yield_) yield_();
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
        if (yield_ && view > 0) yield_();
        throwIfStopped(job);
        sendProgress(job, protocol::SliceReply{view, request.width, request.height, format},
                     renderer_.readView(view, plan.read), format, messages);
      }
    }
    throwIfStopped(job);
    if (releaseAfter_) {
      last_.reset();  // run() releases the frame memory after this request
    } else if (shared_.scenes.keepFrame(lane_, plan.frame.gpuBytes)) {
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
    item.lane = lane_;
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
           p.focus == q.focus && o == r;
  }

  Renderer& renderer_;
  OutputStage& output_;
  bool releaseAfter_ = false;
  std::optional<LastFrame> last_;
  const Config& config_;
  RenderWorker::Shared shared_;
  const Lane lane_;
  const LocalScene local_;
  const bool smallLane_;
  const std::function<void()> yield_;
};

}  // namespace

// Whether the small lane is running a job.
class SmallLaneActivity {
 public:
  void started() {
    std::lock_guard lock(mutex_);
    ++started_;
    since_ = Clock::now();
  }
  void ended() {
    {
      std::lock_guard lock(mutex_);
      ++ended_;
    }
    idle_.notify_all();
  }
  // Main thread: waits while the small lane runs a job that started less than kMaxYield ago,
  // until that job ends (not until the lane is idle: between two small jobs the main thread
  // gets at least one stage, so a flood of them slows it but cannot stop it).
  void yield() {
    std::unique_lock lock(mutex_);
    if (ended_ == started_) return;
    const std::uint64_t running = started_;
    idle_.wait_until(lock, since_ + kMaxYield, [&] { return ended_ >= running; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable idle_;
  std::uint64_t started_ = 0, ended_ = 0;  // small jobs
  Clock::time_point since_;                // when the last one started
};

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
  // The encoder and the small lane start first, at the daemon's priority; then this thread
  // lowers its own, and the main renderer's driver threads (llvmpipe's rasterizers, created with
  // its context) inherit it.
  OutputStage output(context, shared.window, shared.queue, kEncoderBudgetBytes);
  std::promise<bool> smallReady;
  std::future<bool> smallUp = smallReady.get_future();
  SmallLaneActivity activity;
  std::thread small(&RenderWorker::runSmallLane, this, std::cref(config), shared,
                    std::ref(output), std::ref(activity), std::move(smallReady));
  // The small lane's context is made before the daemon takes requests, so which lane a job
  // takes never changes while it runs.
  smallLaneUp_ = smallUp.get();
  std::optional<Renderer> renderer;
  try {
    renderer.emplace();
  } catch (...) {
    shared.queue.close();
    small.join();
    ready.set_exception(std::current_exception());
    return;
  }
  ready.set_value({renderer->info(), renderer->limits()});

  std::function<void()> yield;
  if (smallLaneUp_) {
    yield = [&activity] { activity.yield(); };
    renderer->setBetweenStages(yield);
  }
  JobRunner runner(*renderer, output, config, shared, Lane::Main, {}, smallLaneUp_, yield);
  while (std::optional<Job> job = shared.queue.pop(popOptions(shared, output, Lane::Main, smallLaneUp_))) {
    logStart(*job, Lane::Main);
    runner.run(*job);
  }
  small.join();  // its replies go out before WorkerStopped
  shared.scenes.clear(*renderer);
  // The encoder sends it after everything queued before it.
  output.push(OutputItem{.kind = ReplyKind::WorkerStopped});
}

RequestQueue::PopOptions RenderWorker::popOptions(Shared shared, OutputStage& output, Lane lane, bool smallLane) {
  RequestQueue::PopOptions options;
  options.lane = lane;
  // A client with more than half its window unread gets nothing new rendered until it reads:
  // its next render could only overflow the window (and end CANCELLED) after costing a frame.
  // Its slices still waiting for the encoder count as unread: a frame is often done before
  // they have reached the window (a 128-view frame of the cube is).
  options.paused = [&window = shared.window, &output](const std::string& peer) {
    return window.pending(peer) + output.waitingFor(peer) > window.capacity() / 2;
  };
  if (smallLane) {
    options.laneOf = [&scenes = shared.scenes](const Job& job) {
      if (!isSmallJob(job.request)) return Lane::Main;
      const auto* render = std::get_if<protocol::RenderRequest>(&job.request);
      return !render || scenes.onSmallLane(render->scene) ? Lane::Small : Lane::Main;
    };
  }
  if (lane == Lane::Small) options.maxWait = kSmallLaneTidy;
  return options;
}

void RenderWorker::logStart(const Job& job, Lane lane) {
  spdlog::debug("render thread ({}): starts {} id=\"{}\" client={} after {:.1f} ms queued",
                laneName(lane), protocol::messageType(job.request), job.id, peerName(job.peer),
                msSince(job.received));
}

void RenderWorker::runSmallLane(const Config& config, Shared shared, OutputStage& output,
                                SmallLaneActivity& activity, std::promise<bool> ready) {
  std::optional<Renderer> renderer;
  try {
    renderer.emplace();
  } catch (const std::exception& e) {
    spdlog::warn("no second GL context for small renders ({}): they share the main thread", e.what());
    ready.set_value(false);
    return;
  }
  ready.set_value(true);
  SceneCopies copies(*renderer, shared.scenes);
  JobRunner runner(*renderer, output, config, shared, Lane::Small, std::ref(copies));
  const RequestQueue::PopOptions options = popOptions(shared, output, Lane::Small, true);
  while (true) {
    std::optional<Job> job = shared.queue.pop(options);
    if (!job) {
      if (shared.queue.closed()) break;
      copies.sync();  // idle: upload what was loaded, free what was unloaded
      continue;
    }
    logStart(*job, Lane::Small);
    activity.started();
    runner.run(*job);
    activity.ended();
  }
  copies.clear();
}

}  // namespace epivol::server
