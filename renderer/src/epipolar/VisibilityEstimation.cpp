#include "epipolar/VisibilityEstimation.h"

#include <algorithm>
#include <string>

#include "epipolar/VolumeContract.h"
#include "epivol/Error.h"

namespace epivol {
namespace {

constexpr int kCountsPerSlot = 3;  // masked in layer k, removed from k + 1, left in k + 1
constexpr GLuint kImageRuns = 0, kImageOut = 1, kImageNextColor = 2, kImageNextNormal = 3,
                 kImageNextSpecular = 4, kUnitNextDepth = 4, kBufferCounts = 5;

}  // namespace

VisibilityEstimation::VisibilityEstimation(ProgramCache& programs) : programs_(programs) {
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glBufferData(GL_SHADER_STORAGE_BUFFER, kMaxSources * kMaxLayers * kCountsPerSlot * 4, nullptr,
               GL_DYNAMIC_READ);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
}

void VisibilityEstimation::beginFrame(FrameInputs&) {
  const GLuint zero = 0;
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  sources_ = 0;
  removedCounted_ = false;
}

void VisibilityEstimation::ensure(int w, int h, bool occluders) {
  if (w != w_ || h != h_) {
    w_ = w;
    h_ = h;
    runs_ = makeTexture2D(GL_R32UI, w, h);
    occluders_.reset();
  }
  if (occluders && !occluders_) occluders_ = makeTexture2D(GL_R32F, w, h);
}

const gl::Program& VisibilityEstimation::program(bool mask, bool specular) {
  std::vector<std::string> defines;
  if (mask) defines.push_back("MASK_LAYER");
  if (mask && specular) defines.push_back("SPECULAR");
  return programs_.get({{{GL_COMPUTE_SHADER, "visibility.comp.glsl"}}, defines});
}

void VisibilityEstimation::dispatch(FrameInputs& in, const gl::Program& prog, const SourceCamera& cam,
                                    int source, int k, const LayerTextures& front) {
  if (source < 0 || source >= kMaxSources || k < 0 || k + 1 >= kMaxLayers)
    throw Error("VisibilityEstimation: source " + std::to_string(source) + " layer " + std::to_string(k) +
                " is past the counters (" + std::to_string(kMaxSources) + " sources, " +
                std::to_string(kMaxLayers) + " layers)");
  const CameraRail& rail = in.rail;
  const int n = rail.views();
  const double halfW = 0.5 * in.options.width * rail.p00();
  // The farthest camera on each side of the source: the views of the rail (the geometry
  // interpolator's virtual views are not output).
  const double right = std::max(0.0, rail.offset(n - 1) - cam.offset);
  const double left = std::max(0.0, cam.offset - rail.offset(0));
  prog.use();
  setEpipolarRail(prog, in, cam);
  prog.set("uReachRight", static_cast<float>(halfW * right));
  prog.set("uReachLeft", static_cast<float>(halfW * left));
  prog.set("uMargin", kMarginPixels);
  prog.set("uInvFar", static_cast<float>(1.0 / rail.params().farPlane));
  prog.set("uSlot", source * kMaxLayers + k);
  bindLayer(front);
  glBindImageTexture(kImageRuns, runs_.id(), 0, GL_FALSE, 0, GL_READ_WRITE, GL_R32UI);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, kBufferCounts, counters_.id());
  glDispatchCompute(static_cast<GLuint>(in.options.height), 1, 1);
  glMemoryBarrier(GL_TEXTURE_FETCH_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT |
                  GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT);
  sources_ = std::max(sources_, source + 1);
  in.timer.mark("visibility");
}

const gl::Texture& VisibilityEstimation::occluders(FrameInputs& in, const SourceCamera& cam, int source,
                                                   int k, const LayerTextures& front) {
  ensure(in.options.width, in.options.height, true);
  const gl::Program& prog = program(false, false);
  glBindImageTexture(kImageOut, occluders_.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_R32F);
  dispatch(in, prog, cam, source, k, front);
  return occluders_;
}

void VisibilityEstimation::maskLayer(FrameInputs& in, const SourceCamera& cam, int source, int k,
                                     const LayerTextures& front, const LayerTextures& next) {
  ensure(in.options.width, in.options.height, false);
  const bool specular = static_cast<bool>(next.specular);
  const gl::Program& prog = program(true, specular);
  glActiveTexture(GL_TEXTURE0 + kUnitNextDepth);
  glBindTexture(GL_TEXTURE_2D, next.depth.id());
  glBindImageTexture(kImageOut, next.depth.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_R32F);
  glBindImageTexture(kImageNextColor, next.color.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA16F);
  glBindImageTexture(kImageNextNormal, next.normal.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA16F);
  if (specular)
    glBindImageTexture(kImageNextSpecular, next.specular.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
  dispatch(in, prog, cam, source, k, front);
  removedCounted_ = true;
  glActiveTexture(GL_TEXTURE0 + kUnitNextDepth);
  glBindTexture(GL_TEXTURE_2D, 0);
}

std::vector<GLuint> VisibilityEstimation::readCounts() const {
  std::vector<GLuint> c(static_cast<size_t>(kMaxSources * kMaxLayers * kCountsPerSlot), 0);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, counters_.id());
  glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, 0, static_cast<GLsizeiptr>(c.size() * 4), c.data());
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  return c;
}

std::vector<std::uint64_t> VisibilityEstimation::pixelsLeft(int source, int layers) const {
  const std::vector<GLuint> c = readCounts();
  std::vector<std::uint64_t> left;
  for (int k = 0; k + 1 < layers; ++k)
    left.push_back(c[static_cast<size_t>((source * kMaxLayers + k) * kCountsPerSlot + 2)]);
  return left;
}

void VisibilityEstimation::report(FrameInputs& in, const std::vector<int>& layers) const {
  in.memory["visibility_estimation"] =
      static_cast<std::uint64_t>(w_) * h_ * (runs_ ? 4 : 0) +
      static_cast<std::uint64_t>(w_) * h_ * (occluders_ ? 4 : 0) + kMaxSources * kMaxLayers * kCountsPerSlot * 4;
  if (sources_ == 0) return;
  const std::vector<GLuint> c = readCounts();
  double masked = 0, removed = 0;
  for (int s = 0; s < std::min(sources_, static_cast<int>(layers.size())); ++s)
    for (int k = 0; k + 1 < std::min(layers[static_cast<size_t>(s)], kMaxLayers); ++k) {
      const size_t slot = static_cast<size_t>((s * kMaxLayers + k) * kCountsPerSlot);
      // Layer k + 1 is the one that loses them (layer k's pixels hiding everything behind).
      const std::string name = "visibility_source" + std::to_string(s) + "_layer" + std::to_string(k + 1);
      if (removedCounted_) {
        in.counters[name + "_removed"] = c[slot + 1];
        removed += c[slot + 1];
      } else {
        in.counters[name + "_masked"] = c[slot];
        masked += c[slot];
      }
    }
  if (removedCounted_)
    in.counters["visibility_removed"] = removed;
  else
    in.counters["visibility_masked"] = masked;
}

}  // namespace epivol
