// The thesis baseline (lines 3640-3700, appendix C): for each view, a G-buffer pass over the
// whole scene, optional SSAO (+ blur), then a composition pass into that view's layer.
#include <cmath>
#include <random>

#include "pipelines/Pipeline.h"

namespace epivol {
namespace {

class DeferredPipeline final : public PipelineImpl {
 public:
  explicit DeferredPipeline(ProgramCache& programs) : programs_(programs) {}

  void render(FrameInputs& in) override {
    const int w = in.options.width, h = in.options.height;
    ensureTargets(w, h, in.options.ssao);
    const bool depthOut = in.volume.hasDepth();

    const auto& gbuffer = programs_.get({{{GL_VERTEX_SHADER, "scene.vert.glsl"},
                                          {GL_FRAGMENT_SHADER, "gbuffer.frag.glsl"}}});
    std::vector<std::string> composeDefines;
    if (depthOut) composeDefines.push_back("DEPTH_OUT");
    const auto& compose = programs_.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                                          {GL_FRAGMENT_SHADER, "compose.frag.glsl"}},
                                         composeDefines});
    const gl::Program* ssao = nullptr;
    const gl::Program* blur = nullptr;
    if (in.options.ssao) {
      ssao = &programs_.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                              {GL_FRAGMENT_SHADER, "ssao.frag.glsl"}}});
      blur = &programs_.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                              {GL_FRAGMENT_SHADER, "ssao_blur.frag.glsl"}}});
    }

    glViewport(0, 0, w, h);
    const glm::dmat4 viewRel = in.rail.viewRelative();
    const glm::dvec3 center = in.rail.params().center;
    const float inf = INFINITY;
    const bool referenceCull = envOn("EPIVOL_REFERENCE_SAMPLE_CULL");
    for (int v = 0; v < in.rail.views(); ++v) {
      const glm::vec2 cam(static_cast<float>(in.rail.offset(v)),
                          static_cast<float>(in.rail.ndcShift(v)));
      // G-buffer.
      glBindFramebuffer(GL_FRAMEBUFFER, gFbo_.id());
      const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2,
                             GL_COLOR_ATTACHMENT3};
      glDrawBuffers(4, bufs);
      const float zero[4] = {0, 0, 0, 0};
      for (int i = 0; i < 4; ++i) glClearBufferfv(GL_COLOR, i, zero);
      glClearBufferfv(GL_DEPTH, 0, std::array<float, 1>{in.depth.clear()}.data());
      glEnable(GL_DEPTH_TEST);
      glDepthFunc(in.depth.func());
      glDepthMask(GL_TRUE);
      gbuffer.use();
      in.setShading(gbuffer);
      gbuffer.set("uView", cam);
      // The reference draws every triangle; EPIVOL_REFERENCE_SAMPLE_CULL=1 culls each view's to
      // its pixel centres as the epipolar sources are (to measure what that would give it).
      const bool culled = referenceCull && cullScene(programs_, in, {cam}, "gbuffer");
      gbuffer.use();
      in.scene.draw(gbuffer, viewRel, center, 1,
                    culled ? ResidentScene::DrawSet::Culled : ResidentScene::DrawSet::All);
      glDisable(GL_DEPTH_TEST);
      glDisable(GL_CULL_FACE);
      in.timer.mark("gbuffer");

      // SSAO.
      if (ssao) {
        glBindFramebuffer(GL_FRAMEBUFFER, aoFbo_.id());
        glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, aoRaw_.id(), 0);
        ssao->use();
        ssao->set("uProj", in.projection(v));
        ssao->set("uShift", cam.y);
        ssao->set("uRadius", ssaoRadius(in));
        glUniform3fv(ssao->uniform("uKernel"), 16, &kernel_[0].x);
        bindTex(0, gPosition_);
        bindTex(1, gNormal_);
        in.drawFullscreen();
        glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, aoBlur_.id(), 0);
        blur->use();
        bindTex(0, aoRaw_);
        in.drawFullscreen();
        in.timer.mark("ssao");
      }

      // Composition into layer v of the volume.
      glBindFramebuffer(GL_FRAMEBUFFER, outFbo_.id());
      glFramebufferTextureLayer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, in.volume.color().id(), 0, v);
      if (depthOut)
        glFramebufferTextureLayer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, in.volume.depth().id(), 0, v);
      glDrawBuffers(depthOut ? 2 : 1, bufs);
      glClearBufferfv(GL_COLOR, 0, zero);
      if (depthOut) glClearBufferfv(GL_COLOR, 1, &inf);
      compose.use();
      in.setShading(compose);
      compose.set("uSpecularOn", in.options.specular ? 1 : 0);
      compose.set("uAOOn", ssao ? 1 : 0);
      bindTex(0, gAlbedo_);
      bindTex(1, gPosition_);
      bindTex(2, gNormal_);
      bindTex(3, gSpecular_);
      bindTex(4, ssao ? aoBlur_ : gAlbedo_);
      in.drawFullscreen();
      in.timer.mark("composition");
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    in.memory["gbuffer"] = gbufferBytes_;
  }

 private:
  static void bindTex(int unit, const gl::Texture& t) {
    glActiveTexture(GL_TEXTURE0 + unit);
    glBindTexture(GL_TEXTURE_2D, t.id());
  }

  static float ssaoRadius(const FrameInputs& in) {
    // A fixed fraction of the scene's size, so AO looks the same at any scale.
    const Bounds& b = in.scene.stats().bounds;
    return static_cast<float>(0.015 * glm::length(b.size()));
  }

  void ensureTargets(int w, int h, bool ssao) {
    if (w != w_ || h != h_) {
      w_ = w;
      h_ = h;
      gAlbedo_ = makeTexture2D(GL_RGBA16F, w, h);
      gPosition_ = makeTexture2D(GL_RGBA32F, w, h);
      gNormal_ = makeTexture2D(GL_RGBA16F, w, h);
      gSpecular_ = makeTexture2D(GL_RGBA8, w, h);
      gDepth_ = makeTexture2D(GL_DEPTH_COMPONENT32F, w, h);
      glBindFramebuffer(GL_FRAMEBUFFER, gFbo_.id());
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, gAlbedo_.id(), 0);
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, gPosition_.id(), 0);
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT2, gNormal_.id(), 0);
      glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT3, gSpecular_.id(), 0);
      glFramebufferTexture(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, gDepth_.id(), 0);
      checkFramebuffer("deferred G-buffer");
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      aoRaw_.reset();
      gbufferBytes_ = static_cast<std::uint64_t>(w) * h * (8 + 16 + 8 + 4 + 4);
    }
    if (ssao && !aoRaw_) {
      aoRaw_ = makeTexture2D(GL_R16F, w, h);
      aoBlur_ = makeTexture2D(GL_R16F, w, h);
      std::mt19937 rng(7);
      std::uniform_real_distribution<float> u(0.0f, 1.0f);
      for (int i = 0; i < 16; ++i) {
        glm::vec3 s(u(rng) * 2 - 1, u(rng) * 2 - 1, u(rng));
        s = glm::normalize(s) * u(rng);
        const float scale = 0.1f + 0.9f * (i / 16.0f) * (i / 16.0f);
        kernel_[i] = s * scale;
      }
      gbufferBytes_ += static_cast<std::uint64_t>(w) * h * 4;
    }
  }

  ProgramCache& programs_;
  int w_ = 0, h_ = 0;
  gl::Framebuffer gFbo_, aoFbo_, outFbo_;
  gl::Texture gAlbedo_{gl::NoCreate}, gPosition_{gl::NoCreate}, gNormal_{gl::NoCreate},
      gSpecular_{gl::NoCreate}, gDepth_{gl::NoCreate}, aoRaw_{gl::NoCreate}, aoBlur_{gl::NoCreate};
  glm::vec3 kernel_[16];
  std::uint64_t gbufferBytes_ = 0;
};

}  // namespace

std::unique_ptr<PipelineImpl> makeDeferredPipeline(ProgramCache& programs) {
  return std::make_unique<DeferredPipeline>(programs);
}

}  // namespace epivol
