#pragma once
// The geometry interpolator (thesis 3.3.2), the reference path of --interpolator geometry:
//   CaptureActivePixels: transform feedback of a layer's non-empty pixels, one record per run
//     start or lone pixel (shaders/capture.*.glsl, coalescing in shaders/epipolar.glsl);
//   DrawDepthLayer: a geometry shader turns each record into quads in its row's epipolar plane
//     (shaders/interpolate.*.glsl), rasterized with a depth test into a ByPlane volume.
#include <algorithm>
#include <cmath>

#include "epipolar/SourceLayers.h"
#include "epipolar/VolumeContract.h"

namespace epivol {

class GeometryInterpolator {
 public:
  explicit GeometryInterpolator(ProgramCache& programs) : programs_(programs) {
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
    setEpipolarRail(prog, in, cam);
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

}  // namespace epivol
