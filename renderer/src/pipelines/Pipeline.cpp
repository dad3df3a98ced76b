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
