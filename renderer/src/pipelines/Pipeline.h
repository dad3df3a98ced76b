#pragma once
// What every pipeline gets for one frame, and the interface it implements. A pipeline fills the
// view volume with all N views of the rail; it records its GPU stages on the frame's timer.
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "ResidentScene.h"
#include "core/Switches.h"
#include "ViewVolume.h"
#include "epivol/CameraRail.h"
#include "epivol/Renderer.h"
#include "gl/Context.h"
#include "gl/Program.h"
#include "gl/StageTimer.h"
#include "gl/Textures.h"

namespace epivol {

// Reversed-Z (glClipControl ZERO_TO_ONE, far = 0) where the context has it: with 32-bit float
// depth this keeps precision even at near/far ratios of 1e5. Classic [-1, 1] depth otherwise.
struct DepthConvention {
  bool reversed = false;
  GLenum func() const { return reversed ? GL_GREATER : GL_LESS; }
  GLenum funcEqual() const { return reversed ? GL_GEQUAL : GL_LEQUAL; }
  float clear() const { return reversed ? 0.0f : 1.0f; }
};

// Light and ambient terms shared by all pipelines (see shaders/common.glsl).
struct Lighting {
  glm::dvec3 towardLightWorld = glm::normalize(glm::dvec3(0.35, 0.9, 0.45));
  glm::vec3 color{0.85f};
  float ambient = 0.3f;
};

struct FrameInputs {
  std::uint64_t sceneId;  // unique per scene and pose for the renderer's lifetime (addresses are reused)
  const ResidentScene& scene;
  const CameraRail& rail;
  const RenderOptions& options;
  ViewVolume& volume;
  gl::StageTimer& timer;
  const gl::Capabilities& caps;
  DepthConvention depth;
  Lighting lighting;
  std::map<std::string, std::uint64_t>& memory;  // pipeline-owned GPU bytes by kind
  std::map<std::string, double>& counters;
  const gl::VertexArray& emptyVao;  // bound for full-screen passes (core profile needs a VAO)
  // Offsets along the rail of the frame's source cameras, where the pipeline knows them before
  // it acquires any: sample culling then culls once for all of them.
  std::vector<double> sourceOffsets{};

  glm::mat4 projection(int view) const;  // symmetric part only: shifts are applied in shaders
  // Sets uLightDir/uLightColor/uAmbient/uProj on a program that includes common.glsl.
  void setShading(const gl::Program& program) const;
  void drawFullscreen() const;
  void drawPoints(GLsizei count) const;  // attribute-less points (gl_VertexID only)
};

// Programs compiled once per context and variant.
class ProgramCache {
 public:
  const gl::Program& get(const gl::ProgramDesc& desc);

 private:
  std::map<std::string, std::unique_ptr<gl::Program>> programs_;
};

class PipelineImpl {
 public:
  virtual ~PipelineImpl() = default;
  virtual ViewVolume::Layout layout(const RenderOptions&) const { return ViewVolume::Layout::ByView; }
  virtual void render(FrameInputs& in) = 0;
};

std::unique_ptr<PipelineImpl> makeDeferredPipeline(ProgramCache& programs);
std::unique_ptr<PipelineImpl> makeMultiviewPipeline(ProgramCache& programs);
// Which cameras of the rail are sources: the centre, the two ends, or hierarchical's choice.
enum class SourceStrategy { Center, Dual, Hierarchical };
std::unique_ptr<PipelineImpl> makeEpipolarPipeline(ProgramCache& programs, SourceStrategy strategy);

// The frame's view as sample culling tests it, from cameras (offset along the rail, NDC shift;
// at most SampleView::kMaxCameras).
ResidentScene::SampleView sampleView(const FrameInputs& in, const std::vector<glm::vec2>& cameras);

// Sample culling (ResidentScene::cullToSamples) for the frame's cameras `cameras` (offset along
// the rail, NDC shift; at most SampleView::kMaxCameras), then draw(DrawSet::Culled). False where
// it is off (EPIVOL_SAMPLE_CULL=0) or the scene's buffers would not fit: then draw them all.
// The work before it is timed as `stage` (the caller's), the cull as stage "sample_cull".
bool cullScene(ProgramCache& programs, FrameInputs& in, const std::vector<glm::vec2>& cameras, const char* stage);

// Small helpers shared by the pipelines.
using gl::makeTexture2D;
void checkFramebuffer(const char* what);

}  // namespace epivol
