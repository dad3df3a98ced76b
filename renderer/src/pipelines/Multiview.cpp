// The strong peer: one submission of the geometry per batch of views, instanced once per view,
// a geometry shader routing each copy to its layer (gl_Layer), forward shading with the same
// lighting as deferred. Views are batched only so the layered depth buffer fits a memory cap.
#include <algorithm>
#include <cmath>

#include "pipelines/Pipeline.h"

namespace epivol {
namespace {

constexpr std::uint64_t kLayeredDepthCap = 512ull << 20;

class MultiviewPipeline final : public PipelineImpl {
 public:
  explicit MultiviewPipeline(ProgramCache& programs) : programs_(programs) {}

  void render(FrameInputs& in) override {
    const int w = in.options.width, h = in.options.height, n = in.rail.views();
    const std::uint64_t perLayer = static_cast<std::uint64_t>(w) * h * 4;
    const int batch = static_cast<int>(std::clamp<std::uint64_t>(
        kLayeredDepthCap / perLayer, 1,
        static_cast<std::uint64_t>(std::min(n, in.caps.maxFramebufferLayers))));
    ensureDepth(w, h, batch);
    const bool depthOut = in.volume.hasDepth();

    std::vector<std::string> defines{"LAYERED"};
    if (depthOut) defines.push_back("DEPTH_OUT");
    const auto& prog = programs_.get({{{GL_VERTEX_SHADER, "scene.vert.glsl"},
                                       {GL_GEOMETRY_SHADER, "layered.geom.glsl"},
                                       {GL_FRAGMENT_SHADER, "forward.frag.glsl"}},
                                      defines});

    std::vector<glm::vec4> views(static_cast<size_t>(n));
    for (int v = 0; v < n; ++v)
      views[v] = glm::vec4(in.rail.offset(v), in.rail.ndcShift(v), 0, 0);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, viewBuffer_.id());
    glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(views.size() * sizeof(glm::vec4)),
                 views.data(), GL_STREAM_DRAW);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, viewBuffer_.id());

    prog.use();
    in.setShading(prog);
    prog.set("uSpecularOn", in.options.specular ? 1 : 0);
    glViewport(0, 0, w, h);
    const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    const float zero[4] = {0, 0, 0, 0};
    const float inf = INFINITY;
    for (int first = 0; first < n; first += batch) {
      const int count = std::min(batch, n - first);
      glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
      // gl_Layer is relative to the batch's first view.
      attachLayers(in, first, count, depthOut);
      glDrawBuffers(depthOut ? 2 : 1, bufs);
      glClearBufferfv(GL_COLOR, 0, zero);
      if (depthOut) glClearBufferfv(GL_COLOR, 1, &inf);
      glClearBufferfv(GL_DEPTH, 0, std::array<float, 1>{in.depth.clear()}.data());
      glEnable(GL_DEPTH_TEST);
      glDepthFunc(in.depth.func());
      glDepthMask(GL_TRUE);
      prog.set("uFirstView", first);
      in.scene.draw(prog, in.rail.viewRelative(), in.rail.params().center, count);
      glDisable(GL_DEPTH_TEST);
      glDisable(GL_CULL_FACE);
      in.timer.mark("multiview");
      if (count < n) copyBack(in, first, count, depthOut);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    in.memory["layered_depth"] = perLayer * static_cast<std::uint64_t>(batch);
    in.counters["multiview_batches"] = std::ceil(static_cast<double>(n) / batch);
  }

 private:
  // With one batch the volume itself is the layered target. With several, each batch renders
  // into scratch layers and is copied into place (glCopyImageSubData, GL 4.3).
  void attachLayers(FrameInputs& in, int /*first*/, int count, bool depthOut) {
    if (count == in.rail.views()) {
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, in.volume.color().id(), 0);
      if (depthOut) glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, in.volume.depth().id(), 0);
    } else {
      ensureScratch(in.options.width, in.options.height, layers_, depthOut);
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, scratchColor_.id(), 0);
      if (depthOut) glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, scratchDepth_.id(), 0);
    }
    glFramebufferTexture(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, depth_.id(), 0);
    checkFramebuffer("multiview layered target");
  }

  void copyBack(FrameInputs& in, int first, int count, bool depthOut) {
    const int w = in.options.width, h = in.options.height;
    glCopyImageSubData(scratchColor_.id(), GL_TEXTURE_2D_ARRAY, 0, 0, 0, 0, in.volume.color().id(),
                       GL_TEXTURE_2D_ARRAY, 0, 0, 0, first, w, h, count);
    if (depthOut)
      glCopyImageSubData(scratchDepth_.id(), GL_TEXTURE_2D_ARRAY, 0, 0, 0, 0,
                         in.volume.depth().id(), GL_TEXTURE_2D_ARRAY, 0, 0, 0, first, w, h, count);
  }


  void ensureDepth(int w, int h, int layers) {
    if (w == w_ && h == h_ && layers == layers_) return;
    w_ = w;
    h_ = h;
    layers_ = layers;
    depth_ = gl::makeTextureArray(GL_DEPTH_COMPONENT32F, w, h, layers);
    scratchColor_.reset();
    scratchDepth_.reset();
  }

  void ensureScratch(int w, int h, int layers, bool depthOut) {
    if (!scratchColor_) scratchColor_ = gl::makeTextureArray(GL_RGBA16F, w, h, layers);
    if (depthOut && !scratchDepth_) scratchDepth_ = gl::makeTextureArray(GL_R32F, w, h, layers);
  }

  ProgramCache& programs_;
  gl::Framebuffer fbo_;
  gl::Buffer viewBuffer_;
  int w_ = 0, h_ = 0, layers_ = 0;
  gl::Texture depth_{gl::NoCreate}, scratchColor_{gl::NoCreate}, scratchDepth_{gl::NoCreate};
};

}  // namespace

std::unique_ptr<PipelineImpl> makeMultiviewPipeline(ProgramCache& programs) {
  return std::make_unique<MultiviewPipeline>(programs);
}

}  // namespace epivol
