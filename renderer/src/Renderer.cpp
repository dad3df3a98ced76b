#include "epivol/Renderer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include <spdlog/spdlog.h>

#include "ResidentScene.h"
#include "ViewVolume.h"
#include "epivol/Error.h"
#include "gl/Context.h"
#include "pipelines/Pipeline.h"

namespace epivol {

std::string_view pipelineName(Pipeline p) {
  switch (p) {
    case Pipeline::Deferred: return "deferred";
    case Pipeline::Multiview: return "multiview";
    case Pipeline::Center: return "center";
    case Pipeline::Dual: return "dual";
  }
  return "?";
}

std::optional<Pipeline> parsePipeline(std::string_view name) {
  for (Pipeline p : {Pipeline::Deferred, Pipeline::Multiview, Pipeline::Center, Pipeline::Dual})
    if (pipelineName(p) == name) return p;
  return std::nullopt;
}

std::vector<std::string> pipelineNames() {
  return {"deferred", "multiview", "center", "dual"};
}

struct Renderer::Impl {
  gl::Context context;
  ProgramCache programs;
  std::unordered_map<SceneId, std::unique_ptr<ResidentScene>> scenes;
  SceneId nextId = 1;
  // What pipelines see as the scene's identity: a new value whenever the scene is re-posed, so
  // per-scene state carried between frames (the epipolar layer plan) never outlives a pose.
  std::unordered_map<SceneId, std::uint64_t> stateKey;
  std::map<Pipeline, std::unique_ptr<PipelineImpl>> pipelines;
  ViewVolume volume;
  gl::StageTimer timer;
  gl::Framebuffer outFbo;
  gl::VertexArray emptyVao;
  gl::Texture outColor{gl::NoCreate}, outDepth{gl::NoCreate};
  int outW = 0, outH = 0;
  bool haveFrame = false;

  explicit Impl(const Options& o) : context(o.debugOutput) {}

  PipelineImpl& pipeline(Pipeline p) {
    auto& slot = pipelines[p];
    if (!slot) {
      switch (p) {
        case Pipeline::Deferred: slot = makeDeferredPipeline(programs); break;
        case Pipeline::Multiview: slot = makeMultiviewPipeline(programs); break;
        case Pipeline::Center: slot = makeEpipolarPipeline(programs, false); break;
        case Pipeline::Dual: slot = makeEpipolarPipeline(programs, true); break;
      }
    }
    return *slot;
  }

  ResidentScene& scene(SceneId id) {
    auto it = scenes.find(id);
    if (it == scenes.end()) throw Error("no resident scene with id " + std::to_string(id));
    return *it->second;
  }
  const ResidentScene& scene(SceneId id) const {
    auto it = scenes.find(id);
    if (it == scenes.end()) throw Error("no resident scene with id " + std::to_string(id));
    return *it->second;
  }

  // Renders tiles of the volume into an RGBA16F (+ R32F depth) target of w x h and reads it
  // back top-down. grid cols x rows starting at firstView; one view is a 1 x 1 grid.
  ImageF extract(int w, int h, int cols, int firstView) {
    if (!haveFrame) throw Error("no frame has been rendered yet");
    const bool depth = volume.hasDepth();
    if (w != outW || h != outH || (depth && !outDepth)) {
      outW = w;
      outH = h;
      outColor = makeTexture2D(GL_RGBA32F, w, h);
      outDepth = makeTexture2D(GL_R32F, w, h);
    }
    const auto& prog = programs.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                                      {GL_FRAGMENT_SHADER, "output.frag.glsl"}}});
    glBindFramebuffer(GL_FRAMEBUFFER, outFbo.id());
    glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, outColor.id(), 0);
    glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, outDepth.id(), 0);
    const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, bufs);
    checkFramebuffer("output");
    glViewport(0, 0, w, h);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    prog.use();
    const bool epi = volume.layout() == ViewVolume::Layout::ByPlane;
    prog.set("uEpipolar", epi ? 1 : 0);
    prog.set("uViewRow0", ViewVolume::kVirtualViews);
    prog.set("uTile", glm::ivec2(volume.width(), volume.height()));
    prog.set("uCols", cols);
    prog.set("uViews", volume.views());
    prog.set("uFirstView", firstView);
    prog.set("uDepthOn", depth ? 1 : 0);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D_ARRAY, volume.color().id());
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D_ARRAY, depth ? volume.depth().id() : volume.color().id());
    glBindVertexArray(emptyVao.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);

    ImageF img;
    img.width = w;
    img.height = h;
    img.rgba.resize(static_cast<size_t>(w) * h * 4);
    std::vector<float> rows(img.rgba.size());
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, w, h, GL_RGBA, GL_FLOAT, rows.data());
    const size_t stride = static_cast<size_t>(w) * 4;
    for (int y = 0; y < h; ++y)  // GL is bottom-up; images are top-down
      std::copy_n(rows.data() + static_cast<size_t>(h - 1 - y) * stride, stride,
                  img.rgba.data() + static_cast<size_t>(y) * stride);
    if (depth) {
      std::vector<float> d(static_cast<size_t>(w) * h);
      glReadBuffer(GL_COLOR_ATTACHMENT1);
      glReadPixels(0, 0, w, h, GL_RED, GL_FLOAT, d.data());
      img.depth.resize(d.size());
      for (int y = 0; y < h; ++y)
        std::copy_n(d.data() + static_cast<size_t>(h - 1 - y) * w, w,
                    img.depth.data() + static_cast<size_t>(y) * w);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    return img;
  }
};

Renderer::Renderer(const Options& options) : impl_(std::make_unique<Impl>(options)) {}
Renderer::~Renderer() = default;

const ContextInfo& Renderer::info() const { return impl_->context.info(); }

Renderer::SceneId Renderer::makeResident(const SceneData& scene) {
  auto resident = std::make_unique<ResidentScene>(scene);
  const SceneId id = impl_->nextId++;
  impl_->scenes.emplace(id, std::move(resident));
  impl_->stateKey[id] = id;
  return id;
}

void Renderer::setInstanceTransforms(SceneId id, std::span<const glm::dmat4> worlds) {
  Impl& im = *impl_;
  if (im.scene(id).setWorld(worlds)) im.stateKey[id] = im.nextId++;
}

void Renderer::release(SceneId id) {
  impl_->scenes.erase(id);
  impl_->stateKey.erase(id);
}
bool Renderer::isResident(SceneId id) const { return impl_->scenes.count(id) != 0; }
SceneStats Renderer::sceneStats(SceneId id) const { return impl_->scene(id).stats(); }

FrameStats Renderer::renderFrame(SceneId sceneId, const CameraRail& rail,
                                 const RenderOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& im = *impl_;
  const ResidentScene& scene = im.scene(sceneId);
  const auto& caps = im.context.caps();
  if (options.width < 1 || options.height < 1 || options.width > caps.maxTextureSize ||
      options.height > caps.maxTextureSize)
    throw Error("view size " + std::to_string(options.width) + "x" +
                std::to_string(options.height) + " is outside 1.." +
                std::to_string(caps.maxTextureSize));
  if (rail.views() > caps.maxArrayLayers)
    throw Error("views " + std::to_string(rail.views()) + " exceed the GL limit of " +
                std::to_string(caps.maxArrayLayers) + " array layers");
  if (options.maxLayers < 1 || options.maxLayers > 64)
    throw Error("max layers must be in 1..64 (got " + std::to_string(options.maxLayers) + ")");

  PipelineImpl& pipeline = im.pipeline(options.pipeline);
  FrameStats stats;
  DepthConvention depth{caps.clipControl};
  if (depth.reversed) glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  im.volume.ensure(pipeline.layout(), options.width, options.height, rail.views(), options.depth);
  FrameInputs in{im.stateKey.at(sceneId), scene, rail, options, im.volume, im.timer, caps, depth, Lighting{},
                 stats.memoryBytes, stats.counters, im.emptyVao};
  im.timer.begin();
  pipeline.render(in);
  glFinish();
  stats.stagesMs = im.timer.resolve(stats.gpuMs);
  im.haveFrame = true;
  stats.memoryBytes["view_volume"] = im.volume.bytes();
  stats.memoryBytes["scene"] = scene.stats().gpuBytes;
  std::uint64_t total = 0;
  for (const auto& [k, v] : stats.memoryBytes) total += v;
  stats.memoryBytes["total"] = total;
  stats.cpuMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

double Renderer::measureFillFloor(int width, int height, int views, int repeats) {
  Impl& im = *impl_;
  const gl::Texture target = gl::makeTextureArray(GL_RGBA16F, width, height, views);
  gl::Framebuffer fbo;
  glBindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, target.id(), 0);
  const GLenum buf = GL_COLOR_ATTACHMENT0;
  glDrawBuffers(1, &buf);
  checkFramebuffer("fill floor");
  const auto& prog = im.programs.get({{{GL_VERTEX_SHADER, "fill.vert.glsl"},
                                       {GL_GEOMETRY_SHADER, "fill.geom.glsl"},
                                       {GL_FRAGMENT_SHADER, "fill.frag.glsl"}}});
  prog.use();
  glViewport(0, 0, width, height);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glBindVertexArray(im.emptyVao.id());
  std::vector<double> ms;
  for (int r = 0; r <= repeats; ++r) {  // the first run warms up
    im.timer.begin();
    glDrawArraysInstanced(GL_TRIANGLES, 0, 3, views);
    im.timer.mark("fill");
    double total = 0;
    im.timer.resolve(total);
    if (r > 0) ms.push_back(total);
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

ImageF Renderer::readView(int view) {
  if (view < 0 || view >= impl_->volume.views())
    throw Error("view " + std::to_string(view) + " is outside 0.." +
                std::to_string(impl_->volume.views() - 1));
  return impl_->extract(impl_->volume.width(), impl_->volume.height(), 1, view);
}

ImageF Renderer::readQuilt(const QuiltLayout& layout) {
  if (layout.tileWidth != impl_->volume.width() || layout.tileHeight != impl_->volume.height())
    throw Error("quilt tiles must match the view size");
  return impl_->extract(layout.width, layout.height, layout.cols, 0);
}

}  // namespace epivol
