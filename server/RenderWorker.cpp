#include "RenderWorker.h"

#include <chrono>
#include <optional>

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

// The protocol's pipeline names are a stable wire vocabulary; the renderer's enum may change.
Pipeline toRenderer(protocol::Pipeline pipeline) {
  switch (pipeline) {
    case protocol::Pipeline::Deferred:
      return Pipeline::Deferred;
    case protocol::Pipeline::Multiview:
      return Pipeline::Multiview;
    case protocol::Pipeline::Center:
      return Pipeline::Center;
    case protocol::Pipeline::Dual:
      return Pipeline::Dual;
  }
  throw RequestError(ErrorCode::Internal, "unmapped pipeline");
}

Bytes encodeImage(const ImageF& image, protocol::ImageFormat format) {
  switch (format) {
    case protocol::ImageFormat::Png:
      return encodePng(toSrgb8(image));
    case protocol::ImageFormat::Exr:
      return encodeExr(image, false);
    case protocol::ImageFormat::Rgba8:
      return toSrgb8(image).rgba;
  }
  throw RequestError(ErrorCode::Internal, "unmapped image format");
}

void throwIfStopped(const Job& job) {
  if (const StopReason reason = job.stop->load(); reason != StopReason::None) {
    throw RequestError(stopError(reason));
  }
}

// Runs jobs on the render thread; one instance lives as long as the thread.
class JobRunner {
 public:
  JobRunner(Renderer& renderer, ReplyChannel& channel, const Config& config,
            RenderWorker::Shared shared)
      : renderer_(renderer), channel_(channel), config_(config), shared_(shared) {}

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
    } catch (const std::bad_alloc&) {
      error = protocol::makeError(ErrorCode::Internal, "out of memory");
    } catch (const std::exception& e) {
      error = protocol::makeError(ErrorCode::Internal, e.what());
    }
    if (error) reply = protocol::encodeError(job.id, *error);
    shared_.queue.finishRunning();
    channel_.send(job.peer, error ? ReplyKind::FinalError : ReplyKind::Final, std::move(reply));
    logRequest(protocol::messageType(job.request), job.id, job.peer, job.received,
               error ? &*error : nullptr, detail);
  }

 private:
  protocol::Reply execute(Job& job, const protocol::LoadSceneRequest& request,
                          std::string& detail) {
    const SceneSource source = resolveSceneSource(request, job.payload, config_.sceneRoot);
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
    const ResidentScene scene = shared_.scenes.use(request.scene);
    const CameraRail rail(
        railFor(request.rail, scene.bounds, static_cast<double>(request.width) / request.height,
                scene.viewHint));
    RenderOptions options;
    options.pipeline = toRenderer(request.pipeline);
    options.width = request.width;
    options.height = request.height;
    const std::optional<QuiltLayout> quilt = quiltLayout(request);
    throwIfStopped(job);

    const FrameStats frame = renderer_.renderFrame(scene.id, rail, options);
    const auto outputStart = Clock::now();
    const protocol::ImageFormat format = request.output.format;
    if (quilt) {
      throwIfStopped(job);
      sendProgress(
          job,
          protocol::QuiltReply{quilt->cols, quilt->rows, quilt->aspect, format, quilt->suffix()},
          encodeImage(renderer_.readQuilt(*quilt), format));
    } else {
      for (int view = 0; view < rail.views(); ++view) {
        throwIfStopped(job);
        sendProgress(job, protocol::SliceReply{view, request.width, request.height, format},
                     encodeImage(renderer_.readView(view), format));
      }
    }
    protocol::DoneReply done{rail.views(), msSince(start), frame.stagesMs};
    // Readback and encoding are server time the client waits for too; the renderer never names
    // a stage "output", so the name stays unique as the protocol requires.
    done.stagesMs.emplace_back("output", msSince(outputStart));
    detail = std::to_string(rail.views()) + " views " + std::to_string(request.width) + "x" +
             std::to_string(request.height) + " " + std::string(wireName(request.pipeline)) + " " +
             std::string(wireName(request.output.kind)) + " " + std::string(wireName(format));
    return done;
  }

  // The quilt's layout; the decoder checked an explicit grid against the pixel limit, the
  // default grid (which may hold a few more tiles than views) is checked here.
  std::optional<QuiltLayout> quiltLayout(const protocol::RenderRequest& request) const {
    if (request.output.kind != protocol::OutputKind::Quilt) return std::nullopt;
    const int views = request.rail.views;
    const QuiltGrid grid = request.output.grid
                               ? QuiltGrid{request.output.grid->cols, request.output.grid->rows}
                               : defaultQuiltGrid(views);
    const std::uint64_t pixels =
        static_cast<std::uint64_t>(grid.cols) * grid.rows * request.width * request.height;
    if (pixels > config_.limits.maxVolumePixels) {
      throw RequestError(
          protocol::tooLargeError("quilt", pixels, config_.limits.maxVolumePixels, "pixels"));
    }
    return makeQuiltLayout(views, request.width, request.height, grid);
  }

  // Slices and quilts wait for room in the client's send window (see SendWindow.h).
  void sendProgress(Job& job, const protocol::Reply& reply, const Bytes& payload) {
    protocol::Frames frames = protocol::encodeReply(job.id, reply, payload);
    switch (shared_.window.acquire(job.peer, frameBytes(frames), *job.stop, kStallTimeout)) {
      case SendWindow::Wait::Granted:
        break;
      case SendWindow::Wait::Stopped:
        throwIfStopped(job);
        break;
      case SendWindow::Wait::Stalled:
        throw RequestError(ErrorCode::Cancelled, "cancelled: the client read nothing for " +
                                                     std::to_string(kStallTimeout.count()) + " s");
    }
    channel_.send(job.peer, ReplyKind::Progress, std::move(frames));
  }

  Renderer& renderer_;
  ReplyChannel& channel_;
  const Config& config_;
  RenderWorker::Shared shared_;
};

}  // namespace

RenderWorker::RenderWorker(zmq::context_t& context, const Config& config, Shared shared)
    : queue_(shared.queue) {
  std::promise<ContextInfo> ready;
  std::future<ContextInfo> info = ready.get_future();
  thread_ = std::thread(&RenderWorker::run, this, std::ref(context), std::cref(config), shared,
                        std::move(ready));
  try {
    gl_ = info.get();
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
                       std::promise<ContextInfo> ready) {
  std::optional<Renderer> renderer;
  try {
    renderer.emplace();
  } catch (...) {
    ready.set_exception(std::current_exception());
    return;
  }
  ready.set_value(renderer->info());
  ReplyChannel channel(context);
  JobRunner runner(*renderer, channel, config, shared);
  while (std::optional<Job> job = shared.queue.pop()) runner.run(*job);
  shared.scenes.clear(*renderer);
  channel.send({}, ReplyKind::WorkerStopped, {});
}

}  // namespace epivol::server
