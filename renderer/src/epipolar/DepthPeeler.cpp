#include "epipolar/DepthPeeler.h"

#include "epipolar/VisibilityEstimation.h"

namespace epivol {

void setDepthOffsetUniforms(const gl::Program& prog, const FrameInputs& in) {
  prog.set("uDepthOffset", in.options.depthOffset ? 1 : 0);
  // s = twice the pixel footprint at depth d: 2 * (2 / (P00 W)) * d (thesis 3.4.1).
  prog.set("uPixelScale", static_cast<float>(4.0 / (in.rail.p00() * in.options.width)));
  prog.set("uRailLength", static_cast<float>(in.rail.params().baseline));
}

void setSourceView(const gl::Program& prog, const FrameInputs& in, const SourceCamera& cam) {
  const auto& focus = in.rail.params().focus;
  prog.set("uView", glm::vec2(static_cast<float>(cam.offset),
                              static_cast<float>(focus ? in.rail.p00() * cam.offset / *focus : 0.0)));
}

int DepthPeeler::acquire(FrameInputs& in, const SourceCamera& cam, int source, int layers) {
  // A source beyond the pair, or a layer peeled after it, reuses the slots.
  if (source >= 2) kept_ = peeled_ = {};
  cam_ = cam;
  source_ = source;
  maxLayers_ = in.options.maxLayers;
  return layers;
}

void DepthPeeler::peelFirstLayers(FrameInputs& in, const SourceCamera& first, const SourceCamera& second) {
  for (int s = 0; s < 2; ++s) {
    acquire(in, s == 0 ? first : second, s, 1);
    firstSlot_ = s;
    peel(in, cam_, 0, query(0));
    peeled_[static_cast<size_t>(s)] = kept_[static_cast<size_t>(s)] = true;
  }
  firstSlot_ = 0;
}

DepthLayers DepthPeeler::depthLayers(int source) const {
  if (source < 0 || source >= 2 || !kept_[static_cast<size_t>(source)]) return {};
  return {&depthArrays_[static_cast<size_t>(source)], &normalArrays_[static_cast<size_t>(source)], 0, 1};
}

const LayerTextures& DepthPeeler::layer(FrameInputs& in, int k) {
  if (k == 0 && source_ < 2 && peeled_[static_cast<size_t>(source_)]) {
    peeled_[static_cast<size_t>(source_)] = false;
    slot_ = source_;
    return current();
  }
  // Any other peel overwrites a slot the pair may still be asked about.
  kept_ = peeled_ = {};
  // Layer k - 1 is current(): what it hides from every camera is masked out of layer k.
  const gl::Texture* occluders =
      visibility_ && k > 0 ? &visibility_->occluders(in, cam_, source_, k - 1, current()) : nullptr;
  peel(in, cam_, k, query(k), occluders);
  return current();
}

void DepthPeeler::report(FrameInputs& in) const { in.memory["source_layers"] = bytes_; }

void DepthPeeler::peel(FrameInputs& in, const SourceCamera& cam, int k, size_t query,
                       const gl::Texture* occluders) {
  const int w = in.options.width, h = in.options.height;
  const bool specular = layerExtra(in.options);
  ensure(w, h, specular);
  slot_ = k == 0 ? firstSlot_ : 1 - slot_;
  LayerTextures& cur = layers_[slot_];
  const LayerTextures& prev = layers_[1 - slot_];

  const std::vector<std::string> defines = sourceDefines(in.options);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, cur.color.id(), 0);
  glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, cur.depth.id(), 0);
  glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT2, cur.normal.id(), 0);
  if (specular) glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT3, cur.specular.id(), 0);
  glFramebufferTexture(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, zbuffer_.id(), 0);
  const GLenum bufs[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2,
                         GL_COLOR_ATTACHMENT3};
  glDrawBuffers(specular ? 4 : 3, bufs);
  checkFramebuffer("depth peeling layer");
  const float zero[4] = {0, 0, 0, 0};
  for (int i = 0; i < (specular ? 4 : 3); ++i) glClearBufferfv(GL_COLOR, i, zero);
  glClearBufferfv(GL_DEPTH, 0, std::array<float, 1>{in.depth.clear()}.data());
  glViewport(0, 0, w, h);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(in.depth.func());
  glDepthMask(GL_TRUE);

  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, occluders ? occluders->id() : prev.depth ? prev.depth.id() : cur.depth.id());
  if (in.options.coverage == Coverage::Extent) {
    // uPrevCoverage: which of its samples are thin.
    const LayerTextures& from = prev.color ? prev : cur;
    glActiveTexture(GL_TEXTURE2);
    glBindTexture(GL_TEXTURE_2D, coverageCodeInNormal(in.options) ? from.normal.id() : from.color.id());
  }

  while (queries_.size() <= query) queries_.emplace_back();
  glBeginQuery(GL_SAMPLES_PASSED, queries_[query].id());
  drawSourceScene(programs_, in, cam, "peel.frag.glsl", defines, [&](const gl::Program& prog) {
    in.setShading(prog);
    setSourceView(prog, in, cam);
    prog.set("uPeel", k);
    setDepthOffsetUniforms(prog, in);
  });
  glEndQuery(GL_SAMPLES_PASSED);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  in.timer.mark("acquisition");
}

std::uint64_t DepthPeeler::samples(size_t query) const {
  GLuint64 n = 0;
  glGetQueryObjectui64v(queries_[query].id(), GL_QUERY_RESULT, &n);
  return n;
}

void DepthPeeler::ensure(int w, int h, bool specular) {
  if (w != w_ || h != h_) {
    w_ = w;
    h_ = h;
    for (auto& l : layers_) {
      l.color = makeTexture2D(GL_RGBA16F, w, h);
      l.depth = makeTexture2D(GL_R32F, w, h);
      l.normal = makeTexture2D(GL_RGBA16F, w, h);
      l.specular.reset();
    }
    for (size_t s = 0; s < 2; ++s) {
      depthArrays_[s] = gl::makeArrayView(layers_[s].depth, GL_R32F);
      normalArrays_[s] = gl::makeArrayView(layers_[s].normal, GL_RGBA16F);
    }
    zbuffer_ = makeTexture2D(GL_DEPTH_COMPONENT32F, w, h);
  }
  if (specular && !layers_[0].specular)
    for (auto& l : layers_) l.specular = makeTexture2D(GL_RGBA8, w, h);
  const std::uint64_t px = static_cast<std::uint64_t>(w) * h;
  bytes_ = 2 * px * (8 + 4 + 8 + (layers_[0].specular ? 4 : 0)) + px * 4;
}

}  // namespace epivol
