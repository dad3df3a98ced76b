// The thesis's two-stage epipolar pipeline (chapter 3).
//   Stage 1, SourceAcquisition (epipolar/SourceLayers.h): depth peeling from the source cameras
//     (centre, or both ends), stopping when an occlusion query counts no fragment or at the
//     layer limit; or single pass: fragment lists resolved into all layers at once.
//   Stage 2, EpipolarInterpolator: CaptureActivePixels (transform feedback of the non-empty
//     pixels of a layer) then DrawDepthLayer (quads in each row's epipolar plane, layered).
// Layers are interleaved with interpolation (peel k, capture k, draw k, peel k + 1, ...), so
// memory holds two layers, not ten: the thesis names this as the way to bound memory.
#include <algorithm>
#include <array>
#include <cmath>

#include "epipolar/DepthPeeler.h"
#include "epipolar/SinglePassAcquisition.h"
#include "pipelines/Pipeline.h"

namespace epivol {
namespace {

// Binds a source layer to the texture units of the contract.
void bindLayer(const LayerTextures& layer) {
  const std::pair<int, const gl::Texture*> units[] = {{contract::kLayerColor, &layer.color},
                                                       {contract::kLayerDepth, &layer.depth},
                                                       {contract::kLayerNormal, &layer.normal},
                                                       {contract::kLayerSpecular, &layer.specular}};
  for (const auto& [unit, tex] : units) {
    glActiveTexture(GL_TEXTURE0 + unit);
    glBindTexture(GL_TEXTURE_2D, *tex ? tex->id() : layer.color.id());
  }
}

class EpipolarInterpolator {
 public:
  explicit EpipolarInterpolator(ProgramCache& programs) : programs_(programs) {
    glBindVertexArray(vao_.id());
    glBindBuffer(GL_ARRAY_BUFFER, pixels_.id());
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, 16, nullptr);
    glBindVertexArray(0);
  }

  void beginFrame(FrameInputs& in) {
    const int w = in.volume.texWidth(), rows = in.volume.texHeight(), layers = in.volume.texLayers();
    if (w != zw_ || rows != zh_ || layers != zl_) {
      zw_ = w;
      zh_ = rows;
      zl_ = layers;
      zbuffer_ = gl::makeTextureArray(GL_DEPTH_COMPONENT32F, w, rows, layers);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
    glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, in.volume.color().id(), 0);
    if (in.volume.hasDepth())
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, in.volume.depth().id(), 0);
    glFramebufferTexture(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, zbuffer_.id(), 0);
    const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(in.volume.hasDepth() ? 2 : 1, bufs);
    checkFramebuffer("epipolar volume");
    const float zero[4] = {0, 0, 0, 0}, inf = INFINITY;
    glClearBufferfv(GL_COLOR, 0, zero);
    if (in.volume.hasDepth()) glClearBufferfv(GL_COLOR, 1, &inf);
    glClearBufferfv(GL_DEPTH, 0, zero);  // depth is near / z, tested with GL_GREATER
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    activePixels_ = 0;
    in.memory["epipolar_depth"] = static_cast<std::uint64_t>(w) * rows * layers * 4;
  }

  // CaptureActivePixels then DrawDepthLayer for the current layer of `cam`. `capacity` bounds
  // the layer's active pixels (its occlusion-query count, or last frame's estimate of it).
  void interpolate(FrameInputs& in, const SourceCamera& cam, int sources,
                   const LayerTextures& layer, std::uint64_t capacity) {
    const int w = in.options.width, h = in.options.height;
    const std::uint64_t pixels = static_cast<std::uint64_t>(w) * h;
    capacity = std::max<std::uint64_t>(1, std::min(capacity, pixels));
    glBindBuffer(GL_ARRAY_BUFFER, pixels_.id());
    if (capacity > capacity_) {
      capacity_ = capacity;
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(capacity * 16), nullptr, GL_DYNAMIC_COPY);
    }
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    peakBytes_ = std::max(peakBytes_, capacity_ * 16);

    const auto& capture = programs_.get({{{GL_VERTEX_SHADER, "capture.vert.glsl"},
                                          {GL_GEOMETRY_SHADER, "capture.geom.glsl"}},
                                         {},
                                         {"tfPixel"}});
    capture.use();
    setRailUniforms(capture, in, cam);
    bindLayer(layer);
    // Draws need a complete framebuffer even with rasterizer discard; the default one of a
    // surfaceless context is not, and single-pass acquisition binds none between layers.
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
    glEnable(GL_RASTERIZER_DISCARD);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, tfo_.id());
    glBindBufferRange(GL_TRANSFORM_FEEDBACK_BUFFER, 0, pixels_.id(), 0,
                      static_cast<GLsizeiptr>(capacity * 16));
    glBeginQuery(GL_TRANSFORM_FEEDBACK_PRIMITIVES_WRITTEN, written_.id());
    glBeginTransformFeedback(GL_POINTS);
    const int runLimit = in.options.coalesce ? kRunLimit : 1;
    in.drawPoints(static_cast<GLsizei>((w + runLimit - 1) / runLimit * h));
    glEndTransformFeedback();
    glEndQuery(GL_TRANSFORM_FEEDBACK_PRIMITIVES_WRITTEN);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, 0);
    glDisable(GL_RASTERIZER_DISCARD);
    in.timer.mark("capture");

    std::vector<std::string> defines;
    if (in.options.specular) defines.push_back("SPECULAR");
    if (in.volume.hasDepth()) defines.push_back("DEPTH_OUT");
    const auto& draw = programs_.get({{{GL_VERTEX_SHADER, "interpolate.vert.glsl"},
                                       {GL_GEOMETRY_SHADER, "interpolate.geom.glsl"},
                                       {GL_FRAGMENT_SHADER, "interpolate.frag.glsl"}},
                                      defines});
    draw.use();
    in.setShading(draw);
    const CameraRail& rail = in.rail;
    const int n = rail.views();
    const double step = n > 1 ? rail.offset(1) - rail.offset(0) : 0.0;
    const double b0 = rail.offset(0);
    const double reach = std::max(std::abs(b0 - step - cam.offset), std::abs(b0 + n * step - cam.offset));
    setRailUniforms(draw, in, cam);
    draw.set("uInvFocus", static_cast<float>(rail.params().focus ? 1.0 / *rail.params().focus : 0.0));
    draw.set("uSrcOffset", static_cast<float>(cam.offset));
    draw.set("uSrcRow", static_cast<float>(cam.row));
    draw.set("uViewOffset0", static_cast<float>(b0));
    draw.set("uBias", 1e-3f);
    draw.set("uBiasNorm", static_cast<float>(reach > 0 ? 1.0 / reach : 0.0));
    draw.set("uNear", static_cast<float>(rail.params().nearPlane));
    draw.set("uZeroToOne", in.depth.reversed ? 1 : 0);
    draw.set("uWiden", 0.05f);
    // Silhouette precedence only matters between sources (dual): measured on the default atrium
    // rail (16 views, 256x192) it lifts the end views from 35 to 46 dB; with one source it would
    // only erode silhouettes against that source's own deeper layers.
    draw.set("uEdgeBias", sources > 1 ? 1.0f : 0.0f);
    draw.set("uSpecularOn", in.options.specular ? 1 : 0);
    bindLayer(layer);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
    glViewport(0, 0, in.volume.texWidth(), in.volume.texHeight());
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_GREATER);
    glDepthMask(GL_TRUE);
    glDisable(GL_CULL_FACE);
    glBindVertexArray(vao_.id());
    glDrawTransformFeedback(GL_POINTS, tfo_.id());
    glBindVertexArray(0);
    glDisable(GL_DEPTH_TEST);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    in.timer.mark("interpolation");

    GLuint written = 0;
    glGetQueryObjectuiv(written_.id(), GL_QUERY_RESULT, &written);
    activePixels_ += written;
  }

  std::uint64_t activePixels() const { return activePixels_; }

  // Pixels a coalesced run may span at most (thesis 3.4.3); 1 turns coalescing off.
  static constexpr int kRunLimit = contract::kRunLimit;
  std::uint64_t bufferBytes() const { return peakBytes_; }

 private:
  // The uniforms of shaders/epipolar.glsl, shared by capture and drawing.
  static void setRailUniforms(const gl::Program& prog, const FrameInputs& in, const SourceCamera& cam) {
    const CameraRail& rail = in.rail;
    const int n = rail.views();
    prog.set("uSize", glm::vec2(in.options.width, in.options.height));
    prog.set("uP00", static_cast<float>(rail.p00()));
    prog.set("uP11", static_cast<float>(rail.p11()));
    prog.set("uSrcShift", static_cast<float>(rail.params().focus ? rail.p00() * cam.offset / *rail.params().focus : 0.0));
    prog.set("uViewStep", static_cast<float>(n > 1 ? rail.offset(1) - rail.offset(0) : 0.0));
    prog.set("uViews", n);
    prog.set("uRunLimit", in.options.coalesce ? kRunLimit : 1);  // <= capture's max_vertices
  }

  ProgramCache& programs_;
  gl::Framebuffer fbo_;
  gl::VertexArray vao_;
  gl::Buffer pixels_;
  gl::TransformFeedback tfo_;
  gl::Query written_;
  gl::Texture zbuffer_{gl::NoCreate};
  int zw_ = 0, zh_ = 0, zl_ = 0;
  std::uint64_t capacity_ = 0, peakBytes_ = 0, activePixels_ = 0;
};

// The compute interpolator (shaders/interpolate.comp.glsl): CaptureActivePixels and
// DrawDepthLayer in one dispatch per layer, one workgroup per epipolar plane, the invocations of
// a workgroup each owning whole view lines, so visibility needs neither a rasterizer nor atomics.
// A float per volume texel holds the nearest depth key between the layers of a frame.
class ComputeInterpolator {
 public:
  explicit ComputeInterpolator(ProgramCache& programs) : programs_(programs) {}

  void beginFrame(FrameInputs& in) {
    const std::uint64_t texels = in.volume.texels();
    if (texels != keyTexels_) {
      keyTexels_ = texels;
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, keys_.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(texels * 4), nullptr, GL_DYNAMIC_COPY);
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, 4, nullptr, GL_DYNAMIC_READ);
    }
    // Empty texels: key 0 (nothing), colour 0, depth +inf.
    auto clear = [](const gl::Buffer& b, GLuint pattern) {
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, b.id());
      glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &pattern);
    };
    clear(keys_, 0);
    clear(counters_, 0);
    clear(in.volume.colorLines(), 0);
    if (in.volume.hasDepth()) clear(in.volume.depthLines(), 0x7F800000u);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    in.memory["epipolar_visibility"] = keyTexels_ * 4;
  }

  void interpolate(FrameInputs& in, const SourceCamera& cam, int sources, const LayerTextures& layer) {
    const CameraRail& rail = in.rail;
    const int n = rail.views();
    // Invocations own view lines: as many as the views, in whole SIMD groups, at most 64.
    const int local = std::min(64, std::max(8, (n + 7) / 8 * 8));
    std::vector<std::string> defines = {"COMPUTE", "LOCAL_SIZE " + std::to_string(local),
                                        "SEGMENT " + std::to_string(kSegment)};
    if (in.options.specular) defines.push_back("SPECULAR");
    if (in.volume.hasDepth()) defines.push_back("DEPTH_OUT");
    const auto& prog = programs_.get({{{GL_COMPUTE_SHADER, "interpolate.comp.glsl"}}, defines});
    prog.use();
    in.setShading(prog);
    const double step = n > 1 ? rail.offset(1) - rail.offset(0) : 0.0;
    const double b0 = rail.offset(0);
    const double reach = std::max(std::abs(b0 - step - cam.offset), std::abs(b0 + n * step - cam.offset));
    prog.set("uSize", glm::vec2(in.options.width, in.options.height));
    prog.set("uP00", static_cast<float>(rail.p00()));
    prog.set("uP11", static_cast<float>(rail.p11()));
    prog.set("uSrcShift", static_cast<float>(rail.params().focus ? rail.p00() * cam.offset / *rail.params().focus : 0.0));
    prog.set("uViewStep", static_cast<float>(step));
    prog.set("uViews", n);
    prog.set("uRunLimit", in.options.coalesce ? EpipolarInterpolator::kRunLimit : 1);
    prog.set("uInvFocus", static_cast<float>(rail.params().focus ? 1.0 / *rail.params().focus : 0.0));
    prog.set("uSrcOffset", static_cast<float>(cam.offset));
    prog.set("uViewOffset0", static_cast<float>(b0));
    prog.set("uBias", 1e-3f);
    prog.set("uBiasNorm", static_cast<float>(reach > 0 ? 1.0 / reach : 0.0));
    prog.set("uNear", static_cast<float>(rail.params().nearPlane));
    prog.set("uWiden", 0.05f);
    prog.set("uEdgeBias", sources > 1 ? 1.0f : 0.0f);
    prog.set("uSpecularOn", in.options.specular ? 1 : 0);
    // Views this source is nearest to; the other source (dual) covers the rest of the rail.
    int first = 0, last = n - 1, otherView = -1;
    double other = cam.offset;
    if (sources > 1 && n > 1) {
      const bool left = cam.row < 0.5 * (n - 1);
      other = left ? rail.offset(n - 1) : rail.offset(0);
      first = left ? 0 : n / 2;
      last = left ? (n - 1) / 2 : n - 1;
      otherView = left ? n - 1 : 0;
    }
    prog.set("uOtherView", otherView);
    prog.set("uPrimaryFirst", first);
    prog.set("uPrimaryLast", last);
    prog.set("uHasOther", sources > 1 && n > 1 ? 1 : 0);
    prog.set("uOtherOffset", static_cast<float>(other - cam.offset));
    prog.set("uOtherShift", static_cast<float>(0.5 * in.options.width * rail.p00() * (cam.offset - other)));
    bindLayer(layer);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kKeys, keys_.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kCounters, counters_.id());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kLineColor, in.volume.colorLines().id());
    if (in.volume.hasDepth())
      glBindBufferBase(GL_SHADER_STORAGE_BUFFER, contract::kLineDepth, in.volume.depthLines().id());
    glDispatchCompute(static_cast<GLuint>(in.options.height), 1, 1);
    // The next layer and the output pass read the same lines.
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
    in.timer.mark("interpolation");
  }

  // Read once per frame, after the last layer.
  std::uint64_t activePixels() const {
    GLuint v = 0;
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
    glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, 4, &v);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
    return v;
  }

 private:
  static constexpr int kSegment = 256;  // source pixels whose quads share memory at once
  ProgramCache& programs_;
  gl::Buffer keys_, counters_;
  std::uint64_t keyTexels_ = 0;
};

class EpipolarPipeline final : public PipelineImpl {
 public:
  EpipolarPipeline(ProgramCache& programs, bool dual)
      : dual_(dual), peeler_(programs), singlePass_(programs, peeler_), interpolator_(programs),
        compute_(programs) {}

  ViewVolume::Layout layout(const RenderOptions& o) const override {
    return o.interpolator == Interpolator::Compute ? ViewVolume::Layout::Lines : ViewVolume::Layout::ByPlane;
  }

  void render(FrameInputs& in) override {
    const int n = in.rail.views();
    std::vector<SourceCamera> sources;
    if (dual_ && n > 1) {
      sources = {{in.rail.offset(0), 0.0}, {in.rail.offset(n - 1), static_cast<double>(n - 1)}};
    } else {
      sources = {{0.0, 0.5 * (n - 1)}};
    }
    const std::uint64_t pixels = static_cast<std::uint64_t>(in.options.width) * in.options.height;
    const bool compute = in.options.interpolator == Interpolator::Compute;
    if (compute)
      compute_.beginFrame(in);
    else
      interpolator_.beginFrame(in);
    // Dynamic layer reduction (thesis 3.4.4): when the last frame had the same scene, rail and
    // options, peel exactly the layers it found non-empty, with buffers sized from its counts,
    // and read this frame's occlusion queries only at the end (one frame late): no stall per
    // layer and no geometry pass that only proves a layer empty. Otherwise probe: peel until a
    // query counts zero, waiting for each.
    SourceAcquisition& acquisition =
        in.options.acquisition == Acquisition::SinglePass ? static_cast<SourceAcquisition&>(singlePass_)
                                                          : peeler_;
    // Single pass knows every layer's exact count once a source is acquired: it needs no plan.
    const bool planned = in.options.layerReduction && in.options.acquisition == Acquisition::Peel &&
                         plan_.matches(in);
    const int maxLayers = in.options.maxLayers;
    std::vector<std::vector<std::uint64_t>> counts(sources.size());
    int totalLayers = 0;
    bool overflow = false;
    for (size_t s = 0; s < sources.size(); ++s) {
      const int layers = acquisition.acquire(in, sources[s], static_cast<int>(s),
                                             planned ? static_cast<int>(plan_.counts[s].size()) : maxLayers);
      const bool late = planned && !acquisition.countsExact();
      int drawn = 0;
      for (int k = 0; k < layers; ++k) {
        const LayerTextures& layer = acquisition.layer(in, k);
        std::uint64_t capacity;
        if (late) {
          // Room for the scene to change a little before the frame after notices.
          capacity = plan_.counts[s][k] + plan_.counts[s][k] / 4 + 1024;
        } else {
          capacity = acquisition.nonEmpty(k);
          counts[s].push_back(capacity);
          if (capacity == 0) break;
        }
        if (compute)
          compute_.interpolate(in, sources[s], static_cast<int>(sources.size()), layer);
        else
          interpolator_.interpolate(in, sources[s], static_cast<int>(sources.size()), layer, capacity);
        ++drawn;
      }
      if (late) {
        for (int k = 0; k < layers; ++k) {
          const std::uint64_t c = acquisition.nonEmpty(k);
          overflow |= std::min(c, pixels) > plan_.counts[s][k] + plan_.counts[s][k] / 4 + 1024;
          counts[s].push_back(c);
        }
      }
      // Per layer: exact non-empty pixels (single pass) or occlusion-query samples (peeling).
      const std::string unit = acquisition.countsExact() ? "_pixels" : "_samples";
      for (size_t k = 0; k < counts[s].size(); ++k)
        in.counters["source" + std::to_string(s) + "_layer" + std::to_string(k) + unit] =
            static_cast<double>(counts[s][k]);
      in.counters["layers_source" + std::to_string(s)] = drawn;
      totalLayers += drawn;
    }
    // Next frame's plan: the non-empty layers; every kProbeInterval frames one more layer past
    // the deepest non-empty one is peeled, in case the scene has grown a layer.
    plan_.remember(in, counts, overflow);
    in.counters["layer_reduction"] = planned ? 1 : 0;
    in.counters["layers"] = totalLayers;
    in.counters["source_views"] = static_cast<double>(sources.size());
    in.counters["active_pixels"] =
        static_cast<double>(compute ? compute_.activePixels() : interpolator_.activePixels());
    acquisition.report(in);
    if (!compute) in.memory["active_pixel_buffer"] = interpolator_.bufferBytes();
  }

 private:
  struct LayerPlan {
    std::uint64_t sceneId = 0;
    RailParams rail;
    RenderOptions options;
    bool valid = false;
    int sinceProbe = 0;
    std::vector<std::vector<std::uint64_t>> counts;  // per source, per layer to peel
    static constexpr int kProbeInterval = 8;

    bool matches(const FrameInputs& in) const {
      const RailParams& a = rail;
      const RailParams& b = in.rail.params();
      const RenderOptions& o = in.options;
      return valid && sceneId == in.sceneId && a.center == b.center && a.target == b.target &&
             a.up == b.up && a.views == b.views && a.baseline == b.baseline &&
             a.fovDeg == b.fovDeg && a.aspect == b.aspect && a.nearPlane == b.nearPlane &&
             a.farPlane == b.farPlane && a.focus == b.focus && options.width == o.width &&
             options.height == o.height && options.maxLayers == o.maxLayers &&
             options.depthOffset == o.depthOffset;
    }

    void remember(const FrameInputs& in, const std::vector<std::vector<std::uint64_t>>& measured,
                  bool overflow) {
      sceneId = in.sceneId;
      rail = in.rail.params();
      options = in.options;
      valid = !overflow;  // a layer outgrew its buffer: probe again next frame
      const bool probe = ++sinceProbe >= kProbeInterval;
      if (probe) sinceProbe = 0;
      counts.assign(measured.size(), {});
      for (size_t s = 0; s < measured.size(); ++s) {
        for (std::uint64_t c : measured[s]) {
          if (c == 0) break;
          counts[s].push_back(c);
        }
        const bool deepestFull = !counts[s].empty() && counts[s].size() == measured[s].size();
        if (probe && deepestFull && static_cast<int>(counts[s].size()) < in.options.maxLayers)
          counts[s].push_back(counts[s].back());
      }
    }
  };

  bool dual_;
  DepthPeeler peeler_;
  SinglePassAcquisition singlePass_;
  EpipolarInterpolator interpolator_;
  ComputeInterpolator compute_;
  LayerPlan plan_;
};

}  // namespace

std::unique_ptr<PipelineImpl> makeEpipolarPipeline(ProgramCache& programs, bool dual) {
  return std::make_unique<EpipolarPipeline>(programs, dual);
}

}  // namespace epivol
