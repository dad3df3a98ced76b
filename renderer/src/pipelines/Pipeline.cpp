#include "pipelines/Pipeline.h"

#include "epipolar/VolumeContract.h"
#include "epivol/Error.h"

namespace epivol {

glm::mat4 FrameInputs::projection(int /*view*/) const {
  // The NDC shift of off-axis views is added in the shaders (clip.x += shift * clip.w), so all
  // views share this matrix.
  glm::dmat4 p = rail.projection(0, depth.reversed);
  p[2][0] = 0.0;
  return glm::mat4(p);
}

void FrameInputs::setShading(const gl::Program& program) const {
  const glm::dvec3 l = glm::dmat3(rail.viewRelative()) * lighting.towardLightWorld;
  program.set("uLightDir", glm::vec3(glm::normalize(l)));
  program.set("uLightColor", lighting.color);
  program.set("uAmbient", lighting.ambient);
  if (program.declares("uProj")) program.set("uProj", projection(0));  // scene passes only
}

ResidentScene::SampleView sampleView(const FrameInputs& in, const std::vector<glm::vec2>& cameras) {
  ResidentScene::SampleView view{in.projection(0), {}, 0, glm::ivec2(in.options.width, in.options.height)};
  for (const glm::vec2& c : cameras) view.cameras.at(static_cast<size_t>(view.count++)) = c;
  return view;
}

bool cullScene(ProgramCache& programs, FrameInputs& in, const std::vector<glm::vec2>& cameras, const char* stage) {
  if (envOff("EPIVOL_SAMPLE_CULL") || cameras.empty() || cameras.size() > ResidentScene::SampleView::kMaxCameras ||
      !in.scene.cullFits(in.caps.maxStorageBlockBytes, in.caps.maxTextureBufferTexels))
    return false;
  const ResidentScene::SampleView view = sampleView(in, cameras);
  const auto program = [&](const char* name) -> const gl::Program& {
    return programs.get({{{GL_COMPUTE_SHADER, "sample_cull.comp.glsl"}}, {name}});
  };
  const ResidentScene::CullPrograms cull{program("CULL_MARK"), program("CULL_SCAN"), program("CULL_SCATTER")};
  in.timer.mark(stage);  // what came before is the caller's
  if (in.scene.cullToSamples(cull, in.rail.viewRelative(), in.rail.params().center, view)) in.timer.mark("sample_cull");
  in.counters["sample_cull"] = 1;  // its buffers are the scene's (ResidentScene::stats().gpuBytes)
  return true;
}

void FrameInputs::drawFullscreen() const {
  glBindVertexArray(emptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

void FrameInputs::drawPoints(GLsizei count) const {
  glBindVertexArray(emptyVao.id());
  glDrawArrays(GL_POINTS, 0, count);
}

const gl::Program& ProgramCache::get(const gl::ProgramDesc& desc) {
  std::string key;
  for (const auto& s : desc.stages) key += s.file + "|";
  for (const auto& d : desc.defines) key += "#" + d;
  for (const auto& v : desc.feedbackVaryings) key += "@" + v;
  auto& slot = programs_[key];
  if (!slot) {
    gl::ProgramDesc full = desc;
    for (auto& d : contract::defines()) full.defines.push_back(std::move(d));
    slot = std::make_unique<gl::Program>(full);
  }
  return *slot;
}

void checkFramebuffer(const char* what) {
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw Error(std::string(what) + ": framebuffer incomplete (status 0x" +
                std::to_string(status) + ")");
}

}  // namespace epivol
