#include "epipolar/SinglePassAcquisition.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>

#include <spdlog/spdlog.h>

#include "epipolar/VisibilityEstimation.h"

namespace epivol {
namespace {

constexpr GLuint kNodeEnd = 0xffffffffu;
constexpr int kCounterHeader = 2;  // nodes, most layers; then one count per layer

// IEEE float to half bits, rounding to nearest even or toward zero (finite inputs).
std::uint16_t toHalf(float f, bool nearest) {
  std::uint32_t x;
  std::memcpy(&x, &f, 4);
  const std::uint32_t sign = (x >> 16) & 0x8000u, ax = x & 0x7fffffffu;
  if (ax >= 0x47800000u) return static_cast<std::uint16_t>(sign | (nearest ? 0x7c00u : 0x7bffu));
  if (ax < 0x38800000u) {  // below 2^-14: a multiple of 2^-24
    const float a = std::fabs(f) * 16777216.0f;
    return static_cast<std::uint16_t>(sign | static_cast<std::uint32_t>(nearest ? std::nearbyint(a) : std::trunc(a)));
  }
  std::uint32_t h = ((((ax >> 23) - 127 + 15) << 10) | ((ax & 0x7fffffu) >> 13));
  const std::uint32_t rest = ax & 0x1fffu;
  if (nearest && (rest > 0x1000u || (rest == 0x1000u && (h & 1u)))) ++h;
  return static_cast<std::uint16_t>(sign | h);
}

}  // namespace

SinglePassAcquisition::SinglePassAcquisition(ProgramCache& programs, DepthPeeler& fallback)
    : programs_(programs), fallback_(fallback) {
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glBufferData(GL_SHADER_STORAGE_BUFFER, (kCounterHeader + kMaxLayers) * 4, nullptr, GL_DYNAMIC_READ);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
}

int SinglePassAcquisition::acquire(FrameInputs& in, const SourceCamera& cam, int source, int layers) {
  if (source == 0) {
    lastFrameNodes_ = 0;
    for (double f : frame_.fragments) lastFrameNodes_ = std::max(lastFrameNodes_, static_cast<std::uint64_t>(f));
    frame_ = {};
    state_ = {};
  }
  slot_ = source % std::max(keep_, 1);
  current() = {};
  current().acquired = true;
  const int w = in.options.width, h = in.options.height;
  const bool specular = layerExtra(in.options);
  const std::uint64_t pixels = static_cast<std::uint64_t>(w) * h;
  // The nodes are bound as one storage block and read by the resolve as a texture buffer of
  // RGBA32UI (16 bytes a texel): both limits bound them.
  const std::uint64_t maxNodeBytes = std::min(in.caps.maxStorageBlockBytes, in.caps.maxTextureBufferTexels * 16);
  const std::uint64_t budget = std::min(in.options.fragmentBudget, maxNodeBytes);
  const std::uint64_t budgetNodes = budget / kNodeBytes;
  if (halfRounding_ == HalfRounding::Unprobed) probeHalfRounding(in);
  ensureTargets(w, h);
  if (capacity_ == 0 || capacity_ > budgetNodes)
    ensureNodes(std::min(budgetNodes, std::max<std::uint64_t>(capacity_, pixels * kInitialNodesPerPixel)));
  // Sized from the scene: what the largest source needed last frame and a quarter more (the
  // first frame's guess, or a scene that lost depth, would otherwise hold memory for nothing).
  const std::uint64_t fit = std::min(budgetNodes, lastFrameNodes_ + lastFrameNodes_ / 4 + 4096);
  if (lastFrameNodes_ > 0 && capacity_ > fit + fit / 2) ensureNodes(fit);
  if (stored_ == 0 || lw_ != w || lh_ != h || lspec_ != specular || slots_ != keep_)
    ensureLayers(w, h, specular, std::min(in.options.maxLayers, std::max(stored_, 4)));

  const int maxLayers = std::min(in.options.maxLayers, layers);
  Readback r;
  for (int attempt = 0;; ++attempt) {
    renderLists(in, cam);
    resolve(in);
    r = readCounters(maxLayers);
    if (r.nodes <= capacity_) break;
    ++frame_.overflows;
    // Every node the pass produced must fit; a quarter more leaves the next frames room.
    if (attempt == 0 && r.nodes <= budgetNodes) {
      ensureNodes(std::min(budgetNodes, r.nodes + r.nodes / 4 + 4096));
      ++frame_.regrows;
      continue;
    }
    // Over budget: this source is peeled this frame; the lists stay as they are.
    ++frame_.fallbacks;
    frame_.fragments.push_back(0);
    current().peeling = true;
    return fallback_.acquire(in, cam, source, layers);
  }
  if (r.layers > stored_) {  // a pixel has more layers than the arrays hold: resolve again
    ensureLayers(w, h, specular, r.layers);
    ++frame_.layerRegrows;
    resolve(in);
    r = readCounters(maxLayers);
  }
  frame_.fragments.push_back(static_cast<double>(r.nodes));
  in.timer.mark("acquisition");
  if (visibility_ && r.layers > 1) r.layers = maskLayers(in, cam, source, r.layers);
  return r.layers;
}

int SinglePassAcquisition::maskLayers(FrameInputs& in, const SourceCamera& cam, int source, int layers) {
  for (int k = 0; k + 1 < layers; ++k)
    visibility_->maskLayer(in, cam, source, k, view(k), view(k + 1));
  std::vector<std::uint64_t>& pixels = current().pixels;
  const std::vector<std::uint64_t> left = visibility_->pixelsLeft(source, layers);
  for (size_t k = 0; k < left.size(); ++k) pixels.at(k + 1) = left[k];
  while (layers > 1 && pixels[static_cast<size_t>(layers - 1)] == 0) --layers;
  pixels.resize(static_cast<size_t>(layers));
  return layers;
}

const LayerTextures& SinglePassAcquisition::layer(FrameInputs& in, int k) {
  if (current().peeling) return fallback_.layer(in, k);
  return view(k);
}

DepthLayers SinglePassAcquisition::depthLayers(int source) const {
  const int s = source % slots_;
  const Slot& st = state_[static_cast<size_t>(s)];
  if (keep_ < 2 || slots_ < 2 || !st.acquired || st.peeling) return {};
  return {&depthArray_, &normalArray_, s * stored_, static_cast<int>(st.pixels.size())};
}

std::uint64_t SinglePassAcquisition::nonEmpty(int k) {
  if (current().peeling) return fallback_.nonEmpty(k);
  const std::vector<std::uint64_t>& pixels = current().pixels;
  return k < static_cast<int>(pixels.size()) ? pixels[static_cast<size_t>(k)] : 0;
}

void SinglePassAcquisition::report(FrameInputs& in) const {
  const std::uint64_t px = static_cast<std::uint64_t>(w_) * h_;
  in.memory["fragment_nodes"] = capacity_ * kNodeBytes;
  in.memory["fragment_heads"] = px * 4 + (kCounterHeader + kMaxLayers) * 4;
  const std::uint64_t perLayer = static_cast<std::uint64_t>(lw_) * lh_ * (8 + 4 + 8 + (lspec_ ? 4 : 0));
  in.memory["source_layers"] = perLayer * static_cast<std::uint64_t>(stored_ * slots_) +
                               (frame_.fallbacks > 0 ? fallback_.bytes() : 0);
  for (size_t s = 0; s < frame_.fragments.size(); ++s)
    in.counters["fragments_source" + std::to_string(s)] = frame_.fragments[s];
  in.counters["fragment_capacity"] = static_cast<double>(capacity_);
  in.counters["acquisition_overflows"] = frame_.overflows;
  in.counters["acquisition_regrows"] = frame_.regrows;
  in.counters["acquisition_fallbacks"] = frame_.fallbacks;
  in.counters["acquisition_layer_regrows"] = frame_.layerRegrows;
  // 0 nearest, 1 toward zero, -1 neither (then layers may differ from peeling's in the last bit)
  in.counters["acquisition_half_rounding"] = halfRounding_ == HalfRounding::Nearest      ? 0
                                            : halfRounding_ == HalfRounding::TowardZero ? 1
                                                                                        : -1;
}

void SinglePassAcquisition::ensureTargets(int w, int h) {
  if (w == w_ && h == h_) return;
  w_ = w;
  h_ = h;
  heads_ = makeTexture2D(GL_R32UI, w, h);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  glFramebufferParameteri(GL_FRAMEBUFFER, GL_FRAMEBUFFER_DEFAULT_WIDTH, w);
  glFramebufferParameteri(GL_FRAMEBUFFER, GL_FRAMEBUFFER_DEFAULT_HEIGHT, h);
  glDrawBuffer(GL_NONE);
  checkFramebuffer("fragment lists");
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

void SinglePassAcquisition::ensureNodes(std::uint64_t nodes) {
  nodes = std::max<std::uint64_t>(nodes, 1);
  if (nodes == capacity_) return;
  capacity_ = nodes;
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, nodes_.id());
  glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(capacity_ * kNodeBytes), nullptr,
               GL_DYNAMIC_COPY);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  nodesView_ = gl::makeBufferTexture(nodes_, GL_RGBA32UI);
}

void SinglePassAcquisition::ensureLayers(int w, int h, bool specular, int layers) {
  layers = std::clamp(layers, 1, kMaxLayers);
  if (w == lw_ && h == lh_ && specular == lspec_ && layers <= stored_ && slots_ == keep_) return;
  // Growing while the second source is acquired keeps the first one's layers.
  const bool keepFirst = slot_ == 1 && keep_ == 2 && slots_ == 2 && w == lw_ && h == lh_ &&
                         specular == lspec_ && state_[0].acquired && !state_[0].peeling;
  const int kept = keepFirst ? stored_ : 0;
  lw_ = w;
  lh_ = h;
  lspec_ = specular;
  stored_ = layers;
  slots_ = keep_;
  const int total = layers * slots_;
  auto grow = [&](gl::Texture& array, GLenum format) {
    gl::Texture next = gl::makeTextureArray(format, w, h, total);
    if (kept > 0)
      glCopyImageSubData(array.id(), GL_TEXTURE_2D_ARRAY, 0, 0, 0, 0, next.id(), GL_TEXTURE_2D_ARRAY, 0, 0, 0,
                         0, w, h, kept);
    array = std::move(next);
  };
  grow(colorArray_, GL_RGBA16F);
  grow(depthArray_, GL_R32F);
  grow(normalArray_, GL_RGBA16F);
  if (specular)
    grow(specularArray_, GL_RGBA8);
  else
    specularArray_.reset();
  // The rows' layer counts, h per slot: the first slot's are kept with its layers.
  std::vector<GLuint> rows(static_cast<size_t>(h) * static_cast<size_t>(slots_), 0u);
  if (kept > 0) {
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, rowLayers_.id());
    glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(h) * 4, rows.data());
  }
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, rowLayers_.id());
  glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(rows.size() * 4), rows.data(), GL_DYNAMIC_COPY);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  views_.clear();
  views_.resize(static_cast<size_t>(total));
  const auto view = gl::makeLayerView;
  for (int k = 0; k < total; ++k) {
    LayerTextures& l = views_[static_cast<size_t>(k)];
    l.rowLayers = &rowLayers_;
    l.row0 = (k / layers) * h;
    l.index = k % layers;
    l.color = view(colorArray_, GL_RGBA16F, k);
    l.depth = view(depthArray_, GL_R32F, k);
    l.normal = view(normalArray_, GL_RGBA16F, k);
    if (specular) l.specular = view(specularArray_, GL_RGBA8, k);
    l.arrays = {&colorArray_, &depthArray_, &normalArray_, specular ? &specularArray_ : nullptr};
    l.slice0 = k - l.index;
  }
}

void SinglePassAcquisition::renderLists(FrameInputs& in, const SourceCamera& cam) {
  std::vector<std::string> defines = sourceDefines(in.options);
  if (halfRounding_ == HalfRounding::TowardZero) defines.push_back("HALF_TOWARD_ZERO");
  const GLuint end = kNodeEnd, zero = 0;
  glClearTexImage(heads_.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, &end);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);

  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  glViewport(0, 0, in.options.width, in.options.height);
  glDisable(GL_DEPTH_TEST);
  glBindBufferBase(GL_ATOMIC_COUNTER_BUFFER, 0, counters_.id());
  glBindBufferRange(GL_SHADER_STORAGE_BUFFER, 0, nodes_.id(), 0,
                    static_cast<GLsizeiptr>(capacity_ * kNodeBytes));
  glBindImageTexture(0, heads_.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
  drawSourceScene(programs_, in, cam, "fraglist.frag.glsl", defines, [&](const gl::Program& prog) {
    in.setShading(prog);
    setSourceView(prog, in, cam);
    prog.set("uCapacity", static_cast<int>(std::min<std::uint64_t>(capacity_, 0x7fffffff)));
  });
  glDisable(GL_CULL_FACE);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT |
                  GL_ATOMIC_COUNTER_BARRIER_BIT);
}

void SinglePassAcquisition::resolve(FrameInputs& in) {
  std::vector<std::string> defines{"MAX_LAYERS " + std::to_string(kMaxLayers)};
  if (layerExtra(in.options)) defines.push_back("LAYER_EXTRA");
  if (in.options.coverage == Coverage::Extent) {
    defines.push_back("COVERAGE_EXTENT");
    if (coverageCodeInNormal(in.options)) defines.push_back("RESOLVE");  // nodeAlpha reads the normal
  }
  const auto& prog = programs_.get({{{GL_COMPUTE_SHADER, "fraglist_resolve.comp.glsl"}}, defines});
  // Only the layer counts restart (a second resolve keeps the node count of the pass).
  const GLuint zero = 0;
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glClearBufferSubData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, 4, (kCounterHeader - 1 + kMaxLayers) * 4,
                       GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  // Empty layer texels must read as zero (depth 0 = empty): clear what the resolve may write.
  const int stored = std::min(stored_, in.options.maxLayers);
  for (const gl::Texture* t : {&colorArray_, &depthArray_, &normalArray_, &specularArray_})
    if (*t)
      glClearTexSubImage(t->id(), 0, 0, 0, slot_ * stored_, in.options.width, in.options.height, stored,
                         t == &depthArray_ ? GL_RED : GL_RGBA, GL_FLOAT, nullptr);
  prog.use();
  setDepthOffsetUniforms(prog, in);
  prog.set("uSize", glm::ivec2(in.options.width, in.options.height));
  prog.set("uMaxLayers", in.options.maxLayers);
  prog.set("uStoredLayers", stored);
  prog.set("uLayerBase", slot_ * stored_);
  prog.set("uRowBase", slot_ * lh_);
  const GLuint none = 0;
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, rowLayers_.id());
  glClearBufferSubData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, static_cast<GLintptr>(slot_) * lh_ * 4,
                       static_cast<GLsizeiptr>(lh_) * 4, GL_RED_INTEGER, GL_UNSIGNED_INT, &none);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, rowLayers_.id());
  prog.set("uReversed", in.depth.reversed ? 1 : 0);
  glBindBufferRange(GL_SHADER_STORAGE_BUFFER, 0, nodes_.id(), 0,
                    static_cast<GLsizeiptr>(capacity_ * kNodeBytes));
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, counters_.id());
  glBindImageTexture(0, heads_.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32UI);
  glBindImageTexture(1, colorArray_.id(), 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_RGBA16F);
  glBindImageTexture(2, depthArray_.id(), 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_R32F);
  glBindImageTexture(3, normalArray_.id(), 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_RGBA16F);
  if (specularArray_)
    glBindImageTexture(4, specularArray_.id(), 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_RGBA8);
  glBindImageTexture(5, nodesView_.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_RGBA32UI);
  glDispatchCompute(static_cast<GLuint>((in.options.width + 7) / 8),
                    static_cast<GLuint>((in.options.height + 7) / 8), 1);
  glMemoryBarrier(GL_TEXTURE_FETCH_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT |
                  GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT);
}

void SinglePassAcquisition::probeHalfRounding(FrameInputs& in) {
  // Values where the two roundings differ (above and below, both signs), ties, a half denormal.
  const float e = 1.0f / 1024.0f;  // one half ulp at 1
  const std::array<float, 16> probe = {1 + 0.75f * e, 1 + 0.25f * e, 1 + 0.5f * e, 1 + 1.5f * e,
                                       -(1 + 0.75f * e), -(2 + 1.5f * e), 0.0377807617f, 0.166137695f,
                                       0.0596618652f, 0.1234567f, 3.1e-6f, -4.7e-7f,
                                       0.999f, 0.7071067f, 37.3f, 1e-3f};
  const gl::Texture target = makeTexture2D(GL_RGBA16F, 4, 1);
  gl::Framebuffer fbo;
  gl::bindSingleTarget(fbo, target, "half rounding probe");
  glViewport(0, 0, 4, 1);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  const auto& prog = programs_.get({{{GL_VERTEX_SHADER, "fullscreen.vert.glsl"},
                                     {GL_FRAGMENT_SHADER, "half_probe.frag.glsl"}},
                                    {}});
  prog.use();
  glUniform4fv(prog.uniform("uProbe"), 4, probe.data());
  in.drawFullscreen();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  std::array<std::uint16_t, 16> got{};
  glBindTexture(GL_TEXTURE_2D, target.id());
  glGetTexImage(GL_TEXTURE_2D, 0, GL_RGBA, GL_HALF_FLOAT, got.data());
  glBindTexture(GL_TEXTURE_2D, 0);
  bool nearest = true, towardZero = true;
  for (size_t i = 0; i < probe.size(); ++i) {
    nearest &= got[i] == toHalf(probe[i], true);
    towardZero &= got[i] == toHalf(probe[i], false);
  }
  halfRounding_ = nearest ? HalfRounding::Nearest : towardZero ? HalfRounding::TowardZero : HalfRounding::Unknown;
  if (halfRounding_ == HalfRounding::Unknown)
    spdlog::warn("single-pass acquisition: the framebuffer's float-to-half conversion is neither "
                 "round-to-nearest nor toward zero; layers may differ from peeling's in the last bit");
}

SinglePassAcquisition::Readback SinglePassAcquisition::readCounters(int maxLayers) {
  std::vector<GLuint> c(kCounterHeader + kMaxLayers, 0);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(c.size() * 4), c.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  Readback r;
  r.nodes = c[0];
  r.layers = std::min(static_cast<int>(c[1]), maxLayers);
  current().pixels.assign(c.begin() + kCounterHeader, c.begin() + kCounterHeader + r.layers);
  return r;
}

}  // namespace epivol
