#include "epivol/Renderer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include <sys/resource.h>
#include <unordered_map>

#include <spdlog/spdlog.h>

#include "ResidentScene.h"
#include "ViewVolume.h"
#include "epivol/Error.h"
#include "epipolar/ComputeInterpolator.h"
#include "epipolar/ResolveShading.h"
#include "epipolar/SinglePassAcquisition.h"
#include "gl/Context.h"
#include "pipelines/Pipeline.h"

namespace epivol {

std::string_view pipelineName(Pipeline p) {
  switch (p) {
    case Pipeline::Deferred: return "deferred";
    case Pipeline::Multiview: return "multiview";
    case Pipeline::Center: return "center";
    case Pipeline::Dual: return "dual";
    case Pipeline::Hierarchical: return "hierarchical";
  }
  return "?";
}

std::optional<Pipeline> parsePipeline(std::string_view name) {
  for (Pipeline p : {Pipeline::Deferred, Pipeline::Multiview, Pipeline::Center, Pipeline::Dual,
                     Pipeline::Hierarchical})
    if (pipelineName(p) == name) return p;
  return std::nullopt;
}

std::string_view interpolatorName(Interpolator i) {
  return i == Interpolator::Geometry ? "geometry" : "compute";
}

std::optional<Interpolator> parseInterpolator(std::string_view name) {
  for (Interpolator i : {Interpolator::Geometry, Interpolator::Compute})
    if (interpolatorName(i) == name) return i;
  return std::nullopt;
}

bool applyOptionWord(RenderOptions& o, std::string_view word) {
  if (auto i = parseInterpolator(word)) {
    o.interpolator = *i;
  } else if (auto acq = parseAcquisition(word)) {
    o.acquisition = *acq;
  } else if (auto sh = parseShading(word)) {
    o.shading = *sh;
  } else if (auto h = parseHeuristic(word)) {
    o.heuristic = *h;
  } else if (word.rfind("holes=", 0) == 0 || word.rfind("sources=", 0) == 0) {
    const bool holes = word[0] == 'h';
    const std::string value(word.substr(holes ? 6 : 8));
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0') return false;
    if (holes)
      o.holeThreshold = v;
    else
      o.maxSourceViews = static_cast<int>(v);
  } else if (word.rfind("coverage=", 0) == 0) {
    const auto c = parseCoverage(word.substr(9));
    if (!c) return false;
    o.coverage = *c;
  } else if (word == "coalesce-off") {
    o.coalesce = false;
  } else if (word == "layer-reduction-off") {
    o.layerReduction = false;
  } else if (word == "neighbour-layers-off") {
    o.askNeighbour = false;
  } else if (word == "specular") {
    o.specular = true;
  } else if (auto m = parseSpecularMode(word)) {
    o.specularMode = *m;
    if (*m == SpecularMode::Piecewise) o.specular = true;
  } else if (word.rfind("splits=", 0) == 0) {
    const std::string value(word.substr(7));
    char* end = nullptr;
    const long v = std::strtol(value.c_str(), &end, 10);
    if (value.empty() || *end != '\0' || v < 0 || v > 1000000) return false;
    o.specularSplits = static_cast<int>(v);  // estimateFrame checks the range
  } else if (word == "visibility-on" || word == "visibility-off") {
    o.visibility = word == "visibility-on";
  } else {
    return false;
  }
  return true;
}

std::vector<std::string> pipelineNames() {
  return {"deferred", "multiview", "center", "dual", "hierarchical"};
}

std::string_view heuristicName(Heuristic h) { return h == Heuristic::Erosion ? "erosion" : "reprojection"; }

std::optional<Heuristic> parseHeuristic(std::string_view name) {
  for (Heuristic h : {Heuristic::Erosion, Heuristic::Reprojection})
    if (heuristicName(h) == name) return h;
  return std::nullopt;
}

std::string_view acquisitionName(Acquisition a) {
  switch (a) {
    case Acquisition::Auto: return "auto";
    case Acquisition::Peel: return "peel";
    case Acquisition::SinglePass: return "single-pass";
  }
  return "?";
}

std::optional<Acquisition> parseAcquisition(std::string_view name) {
  for (Acquisition a : {Acquisition::Auto, Acquisition::Peel, Acquisition::SinglePass})
    if (acquisitionName(a) == name) return a;
  return std::nullopt;
}

std::string_view specularModeName(SpecularMode m) {
  return m == SpecularMode::Piecewise ? "piecewise" : "fragment";
}

std::optional<SpecularMode> parseSpecularMode(std::string_view name) {
  for (SpecularMode m : {SpecularMode::Fragment, SpecularMode::Piecewise})
    if (specularModeName(m) == name) return m;
  return std::nullopt;
}

std::string_view coverageName(Coverage c) {
  switch (c) {
    case Coverage::Auto: return "auto";
    case Coverage::Point: return "point";
    case Coverage::Extent: return "extent";
  }
  return "?";
}

std::optional<Coverage> parseCoverage(std::string_view name) {
  for (Coverage c : {Coverage::Auto, Coverage::Point, Coverage::Extent})
    if (coverageName(c) == name) return c;
  return std::nullopt;
}

bool coverageExtentApplies(const RenderOptions& o) {
  return isEpipolar(o.pipeline) && o.interpolator == Interpolator::Compute && !o.visibility;
}

// The modes asked for accuracy rather than speed, where auto takes the extent whenever it
// applies: resolve shading (exact texture, now exact edges too) and the hierarchical pipeline
// (more sources for thin occluders, whose edges the extent places).
namespace {
bool accuracyMode(const RenderOptions& o) {
  return o.shading == Shading::Resolve || o.pipeline == Pipeline::Hierarchical;
}
}  // namespace

Coverage resolveCoverage(const RenderOptions& o, std::uint64_t thinTriangles,
                         std::uint64_t maskedTriangles, std::uint64_t sceneTriangles) {
  if (o.coverage != Coverage::Auto) return o.coverage;
  if (accuracyMode(o) && coverageExtentApplies(o)) return Coverage::Extent;
  const auto enough = [&](std::uint64_t n) {
    return n >= kAutoThinTriangles && static_cast<double>(n) >= kAutoThinShare * static_cast<double>(sceneTriangles);
  };
  return coverageExtentApplies(o) && (enough(thinTriangles) || enough(maskedTriangles)) ? Coverage::Extent
                                                                                         : Coverage::Point;
}

std::string_view shadingName(Shading s) { return s == Shading::Resolve ? "resolve" : "source"; }

std::optional<Shading> parseShading(std::string_view name) {
  for (Shading s : {Shading::Source, Shading::Resolve})
    if (shadingName(s) == name) return s;
  return std::nullopt;
}

std::vector<std::string> acquisitionNames() { return {"auto", "peel", "single-pass"}; }

Acquisition resolveAcquisition(Acquisition requested, int lastFrameLayers) {
  if (requested != Acquisition::Auto) return requested;
  return lastFrameLayers == 1 ? Acquisition::Peel : Acquisition::SinglePass;
}

namespace {
double processCpuMs() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-3;
}
}  // namespace


namespace {

constexpr std::uint64_t kOutputTexelBytes = 16 + 4;  // RGBA32F colour + R32F depth target

std::string str(std::uint64_t v) { return std::to_string(v); }

// A quilt is assembled in one draw when its float target is small and within the texture limit;
// otherwise view by view.
bool quiltInOnePass(const RenderLimits& limits, const QuiltLayout& layout,
                    std::uint64_t pieceBytes) {
  return layout.width <= limits.maxTextureSize && layout.height <= limits.maxTextureSize &&
         static_cast<std::uint64_t>(layout.width) * layout.height * kOutputTexelBytes <=
             4 * pieceBytes;
}

// "<what> too large: needed <N> <unit>, limit <M> <unit> (<why>)", the protocol's TOO_LARGE form.
void checkAtMost(const char* what, std::uint64_t value, std::uint64_t limit, const char* unit,
                 const char* why) {
  if (value > limit)
    throw Error(std::string(what) + " too large: needed " + str(value) + " " + unit + ", limit " +
                    str(limit) + " " + unit + " (" + why + ")",
                ErrorKind::TooLarge);
}

}  // namespace

Interpolator effectiveInterpolator(const RenderLimits& limits, const RenderOptions& options, int views) {
  const std::uint64_t texels = static_cast<std::uint64_t>(options.width) * options.height *
                               static_cast<std::uint64_t>(std::max(views, 1));
  // The compute interpolator writes the lines through an image (a texture buffer); the output
  // pass reads them as a storage buffer.
  return options.interpolator == Interpolator::Compute && texels * 8 <= limits.maxStorageBlockBytes &&
                 texels <= limits.maxTextureBufferTexels
             ? Interpolator::Compute
             : Interpolator::Geometry;
}

FrameCost estimateFrame(const RenderLimits& limits, const RenderOptions& options, int views,
                        const std::optional<QuiltLayout>& quilt, std::uint64_t pieceBytes) {
  const int w = options.width, h = options.height;
  if (w < 1 || h < 1)
    throw Error("view size " + std::to_string(w) + "x" + std::to_string(h) +
                    " must be at least 1x1",
                ErrorKind::BadInput);
  if (views < 1)
    throw Error("views must be at least 1, got " + std::to_string(views), ErrorKind::BadInput);
  if (options.maxLayers < 1 || options.maxLayers > 64)
    throw Error("max layers must be in 1..64 (got " + std::to_string(options.maxLayers) + ")",
                ErrorKind::BadInput);
  if (options.specularMode == SpecularMode::Piecewise &&
      (options.specularSplits < 1 || options.specularSplits > kMaxSpecularSplits))
    throw Error("specular splits must be in 1.." + std::to_string(kMaxSpecularSplits) + " (got " +
                    std::to_string(options.specularSplits) + ")",
                ErrorKind::BadInput);
  const std::uint64_t maxTex = static_cast<std::uint64_t>(std::max(limits.maxTextureSize, 0));
  const std::uint64_t maxLayers = static_cast<std::uint64_t>(std::max(limits.maxArrayLayers, 0));
  checkAtMost("view width", w, maxTex, "pixels", "GL_MAX_TEXTURE_SIZE");
  checkAtMost("view height", h, maxTex, "pixels", "GL_MAX_TEXTURE_SIZE");
  const std::uint64_t px = static_cast<std::uint64_t>(w) * h;
  const std::uint64_t n = static_cast<std::uint64_t>(views);
  const std::uint64_t volumeTexelBytes = 8 + (options.depth ? 4 : 0);

  FrameCost cost;
  switch (options.pipeline) {
    case Pipeline::Deferred:
      checkAtMost("views", n, maxLayers, "views",
                  "GL_MAX_ARRAY_TEXTURE_LAYERS: the view volume has one layer per view");
      cost.volumeBytes = px * n * volumeTexelBytes;
      // G-buffer: albedo RGBA16F, position RGBA32F, normal RGBA16F, specular RGBA8, depth 32F.
      cost.gpuBytes = px * (8 + 16 + 8 + 4 + 4) + (options.ssao ? px * 4 : 0);
      break;
    case Pipeline::Multiview: {
      checkAtMost("views", n, maxLayers, "views",
                  "GL_MAX_ARRAY_TEXTURE_LAYERS: the view volume has one layer per view");
      cost.volumeBytes = px * n * volumeTexelBytes;
      // The layered depth buffer is batched under 512 MiB (Multiview.cpp); with more than one
      // batch, scratch colour (and depth) layers of the batch's size.
      const std::uint64_t fbLayers =
          static_cast<std::uint64_t>(std::max(limits.maxFramebufferLayers, 1));
      const std::uint64_t batch =
          std::clamp<std::uint64_t>((512ull << 20) / (px * 4), 1, std::min(n, fbLayers));
      cost.gpuBytes = px * batch * 4 + (batch < n ? px * batch * volumeTexelBytes : 0);
      break;
    }
    case Pipeline::Center:
    case Pipeline::Dual:
    case Pipeline::Hierarchical: {
      // What only the compute interpolator does: refused when another is asked for (BadInput,
      // `why` added to the message), or when its volume does not fit this context (TooLarge).
      const bool compute = effectiveInterpolator(limits, options, views) == Interpolator::Compute;
      const auto askedCompute = [&](const std::string& what, const std::string& why = "") {
        if (options.interpolator != Interpolator::Compute)
          throw Error(what + " needs the compute interpolator (got --interpolator " +
                          std::string(interpolatorName(options.interpolator)) + why + ")",
                      ErrorKind::BadInput);
      };
      const auto fitsCompute = [&](const std::string& what) {
        if (!compute)
          throw Error(what + " needs the compute interpolator, whose volume of " + std::to_string(px * n) +
                          " texels exceeds this context's storage block or texture buffer limit",
                      ErrorKind::TooLarge);
      };
      if (options.pipeline == Pipeline::Hierarchical) {
        askedCompute("--pipeline hierarchical");
        if (options.maxSourceViews < 2 || options.maxSourceViews > 64)
          throw Error("max source views must be in 2..64 (got " + std::to_string(options.maxSourceViews) + ")",
                      ErrorKind::BadInput);
        if (!(options.holeThreshold >= 0 && options.holeThreshold <= 100))
          throw Error("hole threshold must be a percentage in [0, 100] (got " +
                          std::to_string(options.holeThreshold) + ")",
                      ErrorKind::BadInput);
      }
      if (options.shading == Shading::Resolve) {
        askedCompute("--shading resolve");
        if (options.specular)
          throw Error("--shading resolve has no specular term yet: use --shading source with "
                      "--specular on", ErrorKind::BadInput);
        fitsCompute("--shading resolve");
      }
      if (options.coverage == Coverage::Extent) {
        // Only the compute interpolator reads a sample's extent.
        askedCompute("--coverage extent");
        if (options.visibility)
          throw Error("--coverage extent does not combine with --visibility on yet (visibility "
                      "masks each layer by the one before, and the swept bands' layers follow "
                      "the ordinary ones): use --coverage point or auto",
                      ErrorKind::BadInput);
        fitsCompute("--coverage extent");
      }
      if (options.specular && options.specularMode == SpecularMode::Piecewise) {
        // Piecewise specular lives in the compute interpolator's shared memory; the geometry
        // path shades per fragment only.
        askedCompute("--spec-mode piecewise", "; the geometry interpolator shades specular per fragment only");
        fitsCompute("--spec-mode piecewise");
      }
      if (compute) {
        // Lines in storage buffers (no virtual views): key + colour in 8 bytes, optional depth
        // float, and at most a float key per texel (deep rails). Peeling: two layers and a
        // z-buffer. Single pass (auto takes it too): every layer of a source resident, of both
        // sources where dual asks the other's (at least four layers each to start, as
        // SinglePassAcquisition allocates them), and its first frame's node buffer (four nodes
        // a pixel) beside the head pointers; a scene with more layers grows past this.
        const std::uint64_t texels = px * n;
        const std::uint64_t layerBytes = 8 + 4 + 8 + (layerExtra(options) ? 4 : 0);
        std::uint64_t sourceBytes = 2 * px * layerBytes + px * 4;
        if (options.acquisition != Acquisition::Peel) {
          const std::uint64_t kept = options.pipeline == Pipeline::Dual && options.askNeighbour ? 2 : 1;
          const std::uint64_t layers = static_cast<std::uint64_t>(std::min(options.maxLayers, 4));
          sourceBytes = kept * layers * px * layerBytes +
                        px * (SinglePassAcquisition::kInitialNodesPerPixel *
                                  SinglePassAcquisition::kNodeBytes +
                              4);
        }
        cost.volumeBytes = texels * volumeTexelBytes;
        cost.gpuBytes = texels * 4 + sourceBytes + ComputeInterpolator::quadSlotBytes(options, limits.softwareThreads);
        break;
      }
      // By epipolar plane: one layer per image row, each W x (views + 2 virtual views).
      checkAtMost("view height", h, maxLayers, "pixels",
                  "GL_MAX_ARRAY_TEXTURE_LAYERS: the epipolar volume has one layer per row");
      checkAtMost("views + 2", n + 2, maxTex, "texels",
                  "GL_MAX_TEXTURE_SIZE: an epipolar plane is views + 2 texels tall");
      const std::uint64_t texels = px * (n + 2);
      cost.volumeBytes = texels * volumeTexelBytes;
      // Its depth buffer, two peeling layers (colour, depth, normal, specular) + a z-buffer,
      // and the transform-feedback buffer of active pixels (16 bytes each).
      cost.gpuBytes = texels * 4 + 2 * px * (8 + 4 + 8 + 4) + px * 4 + px * 16;
      break;
    }
  }
  cost.gpuBytes += cost.volumeBytes;
  const std::uint64_t viewImageBytes = px * (16 + (options.depth ? 4 : 0));
  cost.hostBytes = viewImageBytes;
  std::uint64_t targetBytes = px * kOutputTexelBytes;
  if (quilt) {
    if (quilt->tileWidth != w || quilt->tileHeight != h)
      throw Error("quilt tiles " + std::to_string(quilt->tileWidth) + "x" +
                      std::to_string(quilt->tileHeight) + " must match the view size " +
                      std::to_string(w) + "x" + std::to_string(h),
                  ErrorKind::BadInput);
    if (quilt->cols < 1 || quilt->rows < 1 ||
        static_cast<std::uint64_t>(quilt->cols) * quilt->rows < n)
      throw Error("quilt grid " + std::to_string(quilt->cols) + "x" + std::to_string(quilt->rows) +
                      " cannot hold " + std::to_string(views) + " views",
                  ErrorKind::BadInput);
    const std::uint64_t qpx = static_cast<std::uint64_t>(quilt->cols) * w *
                              static_cast<std::uint64_t>(quilt->rows) * h;
    cost.hostBytes = qpx * (16 + (options.depth ? 4 : 0));
    if (quiltInOnePass(limits, *quilt, pieceBytes)) targetBytes = qpx * kOutputTexelBytes;
  }
  cost.gpuBytes += targetBytes;
  return cost;
}

FrameCost estimateNative(const RenderLimits& limits, const Calibration& cal,
                         std::uint64_t pieceBytes) {
  const std::uint64_t maxTex = static_cast<std::uint64_t>(std::max(limits.maxTextureSize, 0));
  checkAtMost("native image width", static_cast<std::uint64_t>(std::max(cal.screenW, 0)), maxTex, "pixels", "GL_MAX_TEXTURE_SIZE");
  checkAtMost("native image height", static_cast<std::uint64_t>(std::max(cal.screenH, 0)), maxTex, "pixels", "GL_MAX_TEXTURE_SIZE");
  const std::uint64_t w = static_cast<std::uint64_t>(std::max(cal.screenW, 1));
  const std::uint64_t h = static_cast<std::uint64_t>(std::max(cal.screenH, 1));
  // The strip height readNative picks: whole rows within 4 readback pieces.
  const std::uint64_t rows = std::clamp<std::uint64_t>(4 * pieceBytes / (w * kOutputTexelBytes), 1, h);
  FrameCost cost;
  cost.gpuBytes = w * rows * kOutputTexelBytes;
  cost.hostBytes = w * h * 16;
  return cost;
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
  std::optional<CameraRail> lastRail;  // the rail of the volume, for refocus

  explicit Impl(const Options& o)
      : context(o.debugOutput), readbackPieceBytes(std::max<std::uint64_t>(o.readbackPieceBytes, 1)) {
    const auto& caps = context.caps();
    limits = {caps.maxTextureSize, caps.maxArrayLayers, caps.maxFramebufferLayers,
              caps.maxStorageBlockBytes, caps.maxTextureBufferTexels, caps.softwareThreads};
    // A software rasterizer's timestamps do not see deferred work; time its stages by the wall.
    const std::string& r = context.info().renderer;
    const char* env = std::getenv("EPIVOL_STAGE_CLOCK");
    const bool wall = env ? std::string(env) == "wall"
                          : r.find("llvmpipe") != std::string::npos ||
                                r.find("softpipe") != std::string::npos;
    timer.setClock(wall ? gl::StageTimer::Clock::WallAfterFinish : gl::StageTimer::Clock::GpuTimestamps);
  }

  PipelineImpl& pipeline(Pipeline p) {
    auto& slot = pipelines[p];
    if (!slot) {
      switch (p) {
        case Pipeline::Deferred: slot = makeDeferredPipeline(programs); break;
        case Pipeline::Multiview: slot = makeMultiviewPipeline(programs); break;
        case Pipeline::Center: slot = makeEpipolarPipeline(programs, SourceStrategy::Center); break;
        case Pipeline::Dual: slot = makeEpipolarPipeline(programs, SourceStrategy::Dual); break;
        case Pipeline::Hierarchical:
          slot = makeEpipolarPipeline(programs, SourceStrategy::Hierarchical);
          break;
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

  // llvmpipe (Mesa 22.3) with rasterizer threads bins draws into "scenes" and keeps each
  // scene's references to the textures it drew with until that scene slot is taken again; a
  // new scene takes the lowest idle slot. Slots that only a large frame's load kept busy thus
  // hold its deleted volume and targets indefinitely (measured: RSS 2.4 GiB over the idle
  // footprint after 8 views of 4096^2; with LP_NUM_THREADS=0 there is one slot and no such
  // memory). Here one slow fill keeps the first slot busy while tiny flushed draws take the
  // next ones in order, so every slot is taken again and lets go of what it held; a last tiny
  // draw after glFinish retakes the first. About 0.1 s; other drivers just draw a few pixels.
  void retireDriverScenes() {
    constexpr int kSlots = 80;  // beyond llvmpipe's MAX_SCENES (64)
    const auto& prog = programs.get({{{GL_VERTEX_SHADER, "fill.vert.glsl"},
                                      {GL_GEOMETRY_SHADER, "fill.geom.glsl"},
                                      {GL_FRAGMENT_SHADER, "fill.frag.glsl"}}});
    prog.use();
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glBindVertexArray(emptyVao.id());
    {
      // 512 x 512 x 16 layers of RGBA16F: 8 MiB, some 4M fragments, tens of milliseconds.
      const gl::Texture slow = gl::makeTextureArray(GL_RGBA16F, 512, 512, 16);
      const gl::Texture tiny = gl::makeTextureArray(GL_RGBA16F, 1, 1, 1);
      gl::Framebuffer slowFbo, tinyFbo;
      gl::bindSingleTarget(slowFbo, slow, "scene retirement");
      gl::bindSingleTarget(tinyFbo, tiny, "scene retirement");
      for (int round = 0; round < 2; ++round) {
        glBindFramebuffer(GL_FRAMEBUFFER, slowFbo.id());
        glViewport(0, 0, 512, 512);
        glDrawArraysInstanced(GL_TRIANGLES, 0, 3, 16);
        glFlush();
        glBindFramebuffer(GL_FRAMEBUFFER, tinyFbo.id());
        glViewport(0, 0, 1, 1);
        for (int i = 0; i < kSlots; ++i) {
          glDrawArraysInstanced(GL_TRIANGLES, 0, 3, 1);
          glFlush();
        }
        glFinish();
      }
      glDrawArraysInstanced(GL_TRIANGLES, 0, 3, 1);
      glFinish();
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glUseProgram(0);
  }

  // The output target: RGBA32F colour + R32F depth of w x h, kept while the size stays.
  void ensureTarget(int w, int h) {
    if (w != outW || h != outH || !outColor) {
      outW = w;
      outH = h;
      outColor = makeTexture2D(GL_RGBA32F, w, h);
      outDepth = makeTexture2D(GL_R32F, w, h);
    }
  }

  // A program that reads the volume (volume_read.glsl) with its layout's and the refocus
  // shear's uniforms set and the volume bound: `fragment` with its defines.
  const gl::Program& volumeReader(const char* fragment, const ReadOptions& read) {
    if (!haveFrame) throw Error("no frame has been rendered yet");
    const bool lines = volume.layout() == ViewVolume::Layout::Lines;
    const bool depth = volume.hasDepth();
    glm::vec2 shear(0.0f);
    if (read.refocus) {
      // Linear in the view index: shift(v) = shift(0) + v * (shift(1) - shift(0)).
      const double s0 = lastRail->refocusShift(0, volume.width(), *read.refocus);
      const double s1 = volume.views() > 1 ? lastRail->refocusShift(1, volume.width(), *read.refocus) : s0;
      shear = glm::vec2(static_cast<float>(s0), static_cast<float>(s1 - s0));
    }
    std::vector<std::string> defines;
    if (lines) defines.push_back("VOLUME_LINES");
    if (read.refocus) defines.push_back("REFOCUS");
    const auto& prog = programs.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                                      {GL_FRAGMENT_SHADER, fragment}},
                                     defines});
    prog.use();
    if (!lines) {
      prog.set("uEpipolar", volume.layout() == ViewVolume::Layout::ByPlane ? 1 : 0);
      prog.set("uViewRow0", volume.viewRow0());
    }
    if (read.refocus) prog.set("uShear", shear);
    prog.set("uTile", glm::ivec2(volume.width(), volume.height()));
    prog.set("uViews", volume.views());
    prog.set("uDepthOn", depth ? 1 : 0);
    if (lines) {
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kOutLineColor, volume.colorLines().id());
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kOutLineDepth,
                       depth ? volume.depthLines().id() : volume.colorLines().id());
    } else {
      glActiveTexture(GL_TEXTURE0);
      glBindTexture(GL_TEXTURE_2D_ARRAY, volume.color().id());
      glActiveTexture(GL_TEXTURE1);
      glBindTexture(GL_TEXTURE_2D_ARRAY, depth ? volume.depth().id() : volume.color().id());
    }
    return prog;
  }

  // Draws the bound program over a w x h target, then copies it into `img` with its top-left
  // corner at (x, y), flipped to top-down, in bounded pieces (depth only when `depth`).
  void drawInto(ImageF& img, int x, int y, int w, int h, bool depth) {
    ensureTarget(w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, outFbo.id());
    glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, outColor.id(), 0);
    glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, outDepth.id(), 0);
    const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, bufs);
    checkFramebuffer("output");
    glViewport(0, 0, w, h);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glBindVertexArray(emptyVao.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);

    const std::size_t offset = static_cast<std::size_t>(y) * img.width + x;
    readTopDown(GL_COLOR_ATTACHMENT0, GL_RGBA, 4, w, h, img.rgba.data() + offset * 4,
                static_cast<std::size_t>(img.width) * 4);
    if (depth)
      readTopDown(GL_COLOR_ATTACHMENT1, GL_RED, 1, w, h, img.depth.data() + offset,
                  static_cast<std::size_t>(img.width));
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
  }

  // Renders tiles of the volume into the output target of w x h: a grid of cols tiles per row
  // starting at firstView (one view is a 1 x 1 grid), then into `img` at (x, y).
  void extractInto(ImageF& img, int x, int y, int w, int h, int cols, int firstView,
                   const ReadOptions& read = {}) {
    const auto& prog = volumeReader("output.frag.glsl", read);
    prog.set("uCols", cols);
    prog.set("uFirstView", firstView);
    drawInto(img, x, y, w, h, volume.hasDepth());
  }

  // glReadPixels of rows [0, h) of an attachment in pieces of at most readbackPieceBytes of the
  // destination (one transfer of a whole 16384 x 8192 float quilt, 2 GiB, crashed Mesa's memcpy),
  // straight into `dst`: GL's rows are bottom-up, so each piece lands on the image rows it
  // becomes, in GL's order, and is turned over there. A staging copy of each piece, as before,
  // was a second quilt-sized allocation per read; on this machine its page faults and copy were
  // about a third of a 64-view float quilt's read-back (docs/BENCHMARKS.md (ad)).
  void readTopDown(GLenum attachment, GLenum format, int channels, int w, int h, float* dst,
                   std::size_t dstStride) {
    const std::size_t rowFloats = static_cast<std::size_t>(w) * channels;
    const std::uint64_t strideBytes = dstStride * sizeof(float);
    const int rowsPerPiece =
        static_cast<int>(std::clamp<std::uint64_t>(readbackPieceBytes / strideBytes, 1, h));
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glPixelStorei(GL_PACK_ROW_LENGTH, static_cast<GLint>(dstStride / channels));
    glReadBuffer(attachment);
    for (int y0 = 0; y0 < h; y0 += rowsPerPiece) {
      const int n = std::min(rowsPerPiece, h - y0);
      // GL rows y0 .. y0 + n - 1 are image rows h - 1 - y0 .. h - y0 - n.
      float* block = dst + static_cast<std::size_t>(h - y0 - n) * dstStride;
      glReadPixels(0, y0, w, n, format, GL_FLOAT, block);
      for (int r = 0; r < n / 2; ++r)
        std::swap_ranges(block + static_cast<std::size_t>(r) * dstStride,
                         block + static_cast<std::size_t>(r) * dstStride + rowFloats,
                         block + static_cast<std::size_t>(n - 1 - r) * dstStride);
    }
    glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  }

  ImageF blankImage(int w, int h) const {
    ImageF img;
    img.width = w;
    img.height = h;
    img.rgba.assign(static_cast<std::size_t>(w) * h * 4, 0.0f);
    if (volume.hasDepth()) img.depth.assign(static_cast<std::size_t>(w) * h, INFINITY);
    return img;
  }

  std::uint64_t readbackPieceBytes = kDefaultReadbackPieceBytes;
  RenderLimits limits;
};

Renderer::Renderer(const Options& options) : impl_(std::make_unique<Impl>(options)) {}
Renderer::~Renderer() = default;

const ContextInfo& Renderer::info() const { return impl_->context.info(); }
std::uint64_t Renderer::glErrors() const { return impl_->context.errors(); }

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
                                 const RenderOptions& requested) {
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = processCpuMs();
  Impl& im = *impl_;
  RenderOptions options = requested;
  options.interpolator = effectiveInterpolator(im.limits, requested, rail.views());
  const ResidentScene& scene = im.scene(sceneId);
  if (options.shading == Shading::Resolve && isEpipolar(options.pipeline)) {
    // Counted as shading_resolve = 0 in the report.
    if (const ResolveFit fit = resolveFit(scene); !fit.whyNot.empty()) {
      spdlog::warn("scene '{}': resolve shading does not fit {}; shading at the source instead",
                   scene.stats().name, fit.whyNot);
      options.shading = Shading::Source;
    }
  }
  const bool autoCoverage = options.coverage == Coverage::Auto && coverageExtentApplies(options) &&
                            !accuracyMode(options);  // those take the extent anyway
  const std::uint64_t thin = autoCoverage ? scene.thinTriangles(rail, options.width, options.height) : 0;
  const std::uint64_t masked = autoCoverage ? scene.cutOffTriangles() : 0;
  options.coverage = resolveCoverage(options, thin, masked, scene.stats().triangles);
  if (options.coverage == Coverage::Extent && scene.hasSwept() &&
      !scene.selectionFits(im.limits.maxStorageBlockBytes, im.limits.maxTextureBufferTexels)) {
    if (requested.coverage == Coverage::Extent)
      throw Error("--coverage extent: scene '" + scene.stats().name + "' is too large for its selection (" +
                      "vertices, adjacency or index lists over one storage block of " +
                      std::to_string(im.limits.maxStorageBlockBytes) + " bytes): use --coverage point or auto",
                  ErrorKind::BadInput);
    options.coverage = Coverage::Point;
  }
  const auto& caps = im.context.caps();
  // As asked: the estimate works out the interpolator itself and names a fallback's cause.
  estimateFrame(im.limits, requested, rail.views(), std::nullopt, im.readbackPieceBytes);

  PipelineImpl& pipeline = im.pipeline(options.pipeline);
  FrameStats stats;
  DepthConvention depth{caps.clipControl};
  if (depth.reversed) glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  im.volume.ensure(pipeline.layout(options), options.width, options.height, rail.views(), options.depth);
  FrameInputs in{im.stateKey.at(sceneId), scene, rail, options, im.volume, im.timer, caps, depth, Lighting{},
                 stats.memoryBytes, stats.counters, im.emptyVao};
  im.timer.begin();
  scene.beginFrame();
  pipeline.render(in);
  glFinish();
  stats.stagesMs = im.timer.resolve(stats.gpuMs);
  stats.counters["stage_clock_wall"] = im.timer.clock() == gl::StageTimer::Clock::WallAfterFinish;
  if (isEpipolar(options.pipeline)) {
    stats.counters["interpolator_compute"] = options.interpolator == Interpolator::Compute;
    stats.counters["coverage_extent"] = options.coverage == Coverage::Extent;
    if (autoCoverage) {  // counted only where they decide
      stats.counters["coverage_thin_triangles"] = static_cast<double>(thin);
      stats.counters["coverage_masked_triangles"] = static_cast<double>(masked);
    }
    if (stats.counters.count("sample_cull") && options.coverage != Coverage::Extent) {  // of the last cull
      stats.counters["sample_cull_triangles"] = static_cast<double>(scene.drawnTriangles());
      stats.counters["sample_cull_kept"] = static_cast<double>(scene.culledKept());
    }
    if (options.coverage == Coverage::Extent) {
      stats.counters["coverage_sweepable_triangles"] = static_cast<double>(scene.sweptTriangles());
      stats.counters["coverage_swept_triangles"] = static_cast<double>(scene.selectedSweptTriangles());
      // Of the rest, those the last selection kept (all of them without sample culling).
      stats.counters["coverage_plain_triangles"] = static_cast<double>(scene.selectedPlainTriangles());
    }
  }
  // CPU time of the whole process over the frame: on a software rasterizer this is the frame's
  // work in core-milliseconds, steady when other processes compete for the cores.
  stats.counters["process_cpu_ms"] = processCpuMs() - cpu0;
  im.haveFrame = true;
  im.lastRail.emplace(rail);
  stats.memoryBytes["view_volume"] = im.volume.bytes();
  stats.memoryBytes["scene"] = scene.stats().gpuBytes;
  std::uint64_t total = 0;
  for (const auto& [k, v] : stats.memoryBytes) total += v;
  stats.memoryBytes["total"] = total;
  // All GPU bytes of the frame (scene included) per pixel of output (N views of W x H).
  stats.counters["memory_bytes_per_output_pixel"] =
      static_cast<double>(total) / (static_cast<double>(options.width) * options.height * rail.views());
  stats.cpuMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

Renderer::FillFloor Renderer::measureFillFloor(int width, int height, int views, int repeats) {
  Impl& im = *impl_;
  const gl::Texture target = gl::makeTextureArray(GL_RGBA16F, width, height, views);
  gl::Framebuffer fbo;
  gl::bindSingleTarget(fbo, target, "fill floor");
  const auto& prog = im.programs.get({{{GL_VERTEX_SHADER, "fill.vert.glsl"},
                                       {GL_GEOMETRY_SHADER, "fill.geom.glsl"},
                                       {GL_FRAGMENT_SHADER, "fill.frag.glsl"}}});
  prog.use();
  glViewport(0, 0, width, height);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glBindVertexArray(im.emptyVao.id());
  // Wall time with glFinish, like the frames: GPU timestamps on llvmpipe do not see the fill.
  // The warm-up draw, untimed, counts the fragments it writes.
  gl::Query filled;
  glBeginQuery(GL_SAMPLES_PASSED, filled.id());
  glDrawArraysInstanced(GL_TRIANGLES, 0, 3, views);
  glEndQuery(GL_SAMPLES_PASSED);
  FillFloor floor;
  GLuint64 fragments = 0;
  glGetQueryObjectui64v(filled.id(), GL_QUERY_RESULT, &fragments);
  floor.fragments = fragments;
  std::vector<double> ms;
  for (int r = 0; r < std::max(repeats, 1); ++r) {
    glFinish();
    const auto t0 = std::chrono::steady_clock::now();
    glDrawArraysInstanced(GL_TRIANGLES, 0, 3, views);
    glFinish();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  std::sort(ms.begin(), ms.end());
  floor.ms = ms[ms.size() / 2];
  return floor;
}

namespace {
void checkRefocus(const ReadOptions& read) {
  if (read.refocus && !(std::isfinite(*read.refocus) && *read.refocus > 0))
    throw Error("refocus: the distance must be finite and > 0 (got " + std::to_string(*read.refocus) + ")",
                ErrorKind::BadInput);
}
}  // namespace

ImageF Renderer::readView(int view, const ReadOptions& read) {
  Impl& im = *impl_;
  if (view < 0 || view >= im.volume.views())
    throw Error("view " + std::to_string(view) + " is outside 0.." +
                    std::to_string(im.volume.views() - 1),
                ErrorKind::BadInput);
  checkRefocus(read);
  ImageF img = im.blankImage(im.volume.width(), im.volume.height());
  im.extractInto(img, 0, 0, img.width, img.height, 1, view, read);
  return img;
}

ImageF Renderer::readQuilt(const QuiltLayout& layout, const ReadOptions& read) {
  Impl& im = *impl_;
  if (!im.haveFrame) throw Error("no frame has been rendered yet");
  checkRefocus(read);
  // The quilt's own checks (tiles match the views, the grid holds them); the frame passed its
  // checks when it was rendered, so the pipeline only has to have the volume's layout.
  RenderOptions shape;
  shape.pipeline = im.volume.layout() == ViewVolume::Layout::ByPlane ? Pipeline::Center
                                                                      : Pipeline::Multiview;
  shape.width = im.volume.width();
  shape.height = im.volume.height();
  estimateFrame(im.limits, shape, im.volume.views(), layout, im.readbackPieceBytes);
  ImageF img = im.blankImage(layout.width, layout.height);
  if (quiltInOnePass(im.limits, layout, im.readbackPieceBytes)) {
    im.extractInto(img, 0, 0, layout.width, layout.height, layout.cols, 0, read);
  } else {
    // View by view into its tile: each target and transfer is one view's size. Tiles beyond
    // the last view stay transparent black (depth +inf), as the one-pass shader writes them.
    for (int v = 0; v < std::min(layout.views, im.volume.views()); ++v)
      im.extractInto(img, layout.tileX(v), layout.tileY(v), layout.tileWidth, layout.tileHeight, 1,
                     v, read);
  }
  // A quilt-sized target is not worth keeping for the next request.
  if (static_cast<std::uint64_t>(im.outW) * im.outH * 20 > im.readbackPieceBytes) {
    im.outColor = gl::Texture{gl::NoCreate};
    im.outDepth = gl::Texture{gl::NoCreate};
  }
  return img;
}

ImageF Renderer::readNative(const Calibration& cal, const ReadOptions& read) {
  Impl& im = *impl_;
  if (!im.haveFrame) throw Error("no frame has been rendered yet");
  checkRefocus(read);
  const int w = cal.screenW, h = cal.screenH;
  if (w < 1 || h < 1 || w > im.limits.maxTextureSize || h > im.limits.maxTextureSize)
    throw Error("native image " + std::to_string(w) + "x" + std::to_string(h) +
                    " must be within 1.." + std::to_string(im.limits.maxTextureSize) +
                    " pixels a side (GL_MAX_TEXTURE_SIZE)",
                ErrorKind::TooLarge);
  const InterleavePhase phase = interleavePhase(cal);
  ImageF img;
  img.width = w;
  img.height = h;
  img.rgba.assign(static_cast<std::size_t>(w) * h * 4, 0.0f);
  // Strips of whole panel rows whose float target stays within the readback pieces' bound
  // (an 8192 x 8192 panel in one RGBA32F + R32F target would be 1.3 GiB).
  const int rows = static_cast<int>(std::clamp<std::uint64_t>(
      4 * im.readbackPieceBytes / (static_cast<std::uint64_t>(w) * kOutputTexelBytes), 1, h));
  for (int y0 = 0; y0 < h; y0 += rows) {  // y0: first row from the bottom
    const int n = std::min(rows, h - y0);
    const auto& prog = im.volumeReader("interleave.frag.glsl", read);
    prog.set("uPhase", glm::uvec3(phase.perSubpixel, phase.perRow, phase.origin));
    prog.set("uPanel", glm::ivec2(w, h));
    prog.set("uOrigin", glm::ivec2(0, y0));
    prog.set("uInvView", cal.invView ? 1 : 0);
    prog.set("uMirror", cal.flipImageX ? 1 : 0);
    im.drawInto(img, 0, h - y0 - n, w, n, false);
  }
  if (static_cast<std::uint64_t>(im.outW) * im.outH * kOutputTexelBytes > im.readbackPieceBytes) {
    im.outColor = gl::Texture{gl::NoCreate};
    im.outDepth = gl::Texture{gl::NoCreate};
  }
  return img;
}

const RenderLimits& Renderer::limits() const { return impl_->limits; }

void Renderer::setBetweenStages(std::function<void()> hook) {
  impl_->timer.setAfterMark(std::move(hook));
}

void Renderer::releaseFrameMemory() {
  Impl& im = *impl_;
  im.pipelines.clear();
  // The driver's bound state (sampler views, the last draw's framebuffer) may keep deleted
  // textures alive until a draw binds others, so one 1 x 1 readback rebinds those slots.
  // Measured on llvmpipe (Mesa 22.3) this frees the readback target, but not the volume of a
  // multiview frame: that stays until a later deferred frame (see server/README.md, Memory).
  im.volume = ViewVolume{};
  im.volume.ensure(ViewVolume::Layout::ByView, 1, 1, 1, false);
  im.outColor = gl::Texture{gl::NoCreate};
  im.outDepth = gl::Texture{gl::NoCreate};
  im.haveFrame = true;
  ImageF tiny = im.blankImage(1, 1);
  im.extractInto(tiny, 0, 0, 1, 1, 1, 0);
  im.haveFrame = false;
  im.retireDriverScenes();
}

}  // namespace epivol
