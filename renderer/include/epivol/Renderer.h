#pragma once
// The public face of the GL side: a headless context, scenes resident on the GPU, and the
// pipelines that fill a view volume (N views of W x H). No GL or EGL type appears here; one
// Renderer belongs to one thread (the daemon's render thread, or the CLI's main thread).
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "epivol/CameraRail.h"
#include "epivol/Image.h"
#include "epivol/Quilt.h"
#include "epivol/Scene.h"

namespace epivol {

enum class Pipeline {
  Deferred,   // thesis baseline: per view G-buffer (+ SSAO) + composition
  Multiview,  // one geometry submission, instanced layered rendering, forward shading
  Center,     // epipolar: depth peeling from the centre camera + interpolation
  Dual,       // epipolar: depth peeling from the end cameras + interpolation
};
std::string_view pipelineName(Pipeline p);
std::optional<Pipeline> parsePipeline(std::string_view name);
std::vector<std::string> pipelineNames();
inline bool isEpipolar(Pipeline p) { return p == Pipeline::Center || p == Pipeline::Dual; }

struct RenderOptions {
  Pipeline pipeline = Pipeline::Deferred;
  int width = 420;           // per view
  int height = 560;
  bool ssao = false;         // deferred (and epipolar acquisition) only
  bool specular = false;     // Blinn-Phong term
  bool depth = false;        // keep per-view depth for readback (EXR Z)
  int maxLayers = 10;        // epipolar: depth-peeling layers per source camera
  bool depthOffset = true;   // epipolar: extended depth offset delta = d s / (E - s)
  bool layerReduction = true;  // epipolar: peel last frame's non-empty layers, queries read late
  bool coalesce = true;        // epipolar: one quad per run of up to 16 pixels of one plane
};

struct ContextInfo {
  std::string platform;  // "device" or "surfaceless"
  std::string vendor, renderer, version;
};

struct SceneStats {
  std::string name;
  std::uint64_t triangles = 0;
  std::uint64_t gpuBytes = 0;
  Bounds bounds;
  int materials = 0;
  int textures = 0;
};

struct FrameStats {
  double cpuMs = 0;  // wall time of the frame on the CPU, including waiting for the GPU
  double gpuMs = 0;  // GL_TIME_ELAPSED over the whole frame
  std::vector<std::pair<std::string, double>> stagesMs;   // GPU time per stage, in order
  std::map<std::string, std::uint64_t> memoryBytes;       // GPU memory this frame used, by kind
  std::map<std::string, double> counters;                 // e.g. layers, active pixels
};

class Renderer {
 public:
  struct Options {
    bool debugOutput = true;  // route KHR_debug messages to the log
  };
  // Creates the headless context: EGL device platform first, EGL_MESA_platform_surfaceless as
  // fallback; requires OpenGL 4.3 core. Throws epivol::Error naming what is missing.
  explicit Renderer(const Options& options);
  Renderer() : Renderer(Options{}) {}
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  const ContextInfo& info() const;

  using SceneId = std::uint64_t;
  // Uploads the scene; it stays resident until release(). Throws epivol::Error when it cannot.
  SceneId makeResident(const SceneData& scene);
  // Re-poses a resident scene: one world transform per SceneData::instances entry, in that
  // order (see poseInstances). Nothing is uploaded again; state the pipelines carry between
  // frames of an unchanged scene is dropped when a transform changes. Throws epivol::Error on a
  // count mismatch or a non-finite matrix.
  void setInstanceTransforms(SceneId id, std::span<const glm::dmat4> worlds);
  void release(SceneId id);
  bool isResident(SceneId id) const;
  SceneStats sceneStats(SceneId id) const;

  // Renders every view of the rail into the view volume. The volume stays valid until the next
  // renderFrame. Throws epivol::Error for bad options (sizes, unknown scene).
  FrameStats renderFrame(SceneId scene, const CameraRail& rail, const RenderOptions& options);

  // Reads back from the last frame: one view (0 = leftmost), linear RGBA, rows top-down, depth
  // when options.depth was set; or the whole quilt, assembled on the GPU from the volume.
  ImageF readView(int view);
  ImageF readQuilt(const QuiltLayout& layout);

  // The fill floor F0 (GPU ms, median of `repeats`): one trivial fragment per texel of a view
  // volume of views x width x height (RGBA16F, the volume's format), layered like multiview.
  // No pipeline can fill its output faster; benchmarks report pipeline time / F0.
  double measureFillFloor(int width, int height, int views, int repeats = 5);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epivol
