#pragma once
// The public face of the GL side: a headless context, scenes resident on the GPU, and the
// pipelines that fill a view volume (N views of W x H). No GL or EGL type appears here; one
// Renderer belongs to one thread (the daemon's render thread, or the CLI's main thread).
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "epivol/Calibration.h"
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
  Hierarchical,  // epipolar: the end cameras, then midpoints while a heuristic predicts holes
};
std::string_view pipelineName(Pipeline p);
std::optional<Pipeline> parsePipeline(std::string_view name);
std::vector<std::string> pipelineNames();
inline bool isEpipolar(Pipeline p) {
  return p == Pipeline::Center || p == Pipeline::Dual || p == Pipeline::Hierarchical;
}

// Hierarchical acquisition's heuristic (epipolar/HierarchicalSources.h).
enum class Heuristic {
  Erosion,       // depth edges swept over a range's extent (thesis listing 3.5)
  Reprojection,  // both ends reprojected into the middle view, disocclusions counted
};
std::string_view heuristicName(Heuristic h);  // "erosion", "reprojection"
std::optional<Heuristic> parseHeuristic(std::string_view name);

// How an epipolar pipeline fills its volume from the source layers (DrawDepthLayer).
enum class Interpolator {
  Geometry,  // quads per active pixel from a geometry shader, rasterized into layered planes
  Compute,   // one compute workgroup per epipolar plane, spans per view, no rasterizer
};
std::string_view interpolatorName(Interpolator i);
std::optional<Interpolator> parseInterpolator(std::string_view name);

// How the epipolar pipelines acquire the depth layers of a source camera.
enum class Acquisition {
  Auto,        // single pass where geometry dominates (resolveAcquisition), peeling otherwise
  Peel,        // depth peeling: one geometry pass per layer (thesis 3.3.1)
  SinglePass,  // one geometry pass into per-pixel fragment lists, layers formed by a resolve
};
std::string_view acquisitionName(Acquisition a);  // "auto", "peel", "single-pass"
std::optional<Acquisition> parseAcquisition(std::string_view name);
std::vector<std::string> acquisitionNames();
// What Auto means, given the most layers a source had in the last frame of the same request
// (0: no such frame): single pass, except after a frame whose sources had one layer each. Peeling
// pays one geometry pass per layer, single pass one pass plus the lists' build and resolve:
// measured on llvmpipe (docs/BENCHMARKS.md), single pass is 1-37 % faster on every bench scene
// with 3-5 layers per source (the atrium at 1-3, DamagedHelmet, the bunny, PineTree, whatever its
// triangle count: PineTree has 1650) and 11 % slower on a cube of one layer. Same views.
Acquisition resolveAcquisition(Acquisition requested, int lastFrameLayers);

// How the epipolar pipelines shade (beyond the thesis).
enum class Shading {
  Source,   // shaded once at the source pixels, colour interpolated (thesis 3.3)
  Resolve,  // texture coordinates, material and Lambert term interpolated; each output texel
            // shaded from its winning sample (epipolar/ResolveShading.h): texture-exact
};
std::string_view shadingName(Shading s);  // "source", "resolve"
std::optional<Shading> parseShading(std::string_view name);

// How the epipolar pipelines evaluate the Blinn-Phong term (--specular on). The reference
// pipelines (deferred, multiview) always shade per fragment.
enum class SpecularMode {
  Fragment,   // per output texel at its own view (beyond the thesis; see DESIGN.md)
  Piecewise,  // thesis 3.5: per source sample at specularSplits + 2 rail positions, one at its
              // highlight's peak view, linear in between (compute interpolator only)
};
std::string_view specularModeName(SpecularMode m);  // "fragment", "piecewise"
std::optional<SpecularMode> parseSpecularMode(std::string_view name);
inline constexpr int kMaxSpecularSplits = 32;

// How the epipolar source cameras sample geometry thinner than a pixel and the edges where a
// surface ends (beyond the thesis; docs/PIPELINES.md "Coverage extent").
enum class Coverage {
  Auto,    // extent where the frame allows it and either shades by resolve, is hierarchical or
           // has thin triangles (resolveCoverage)
  Point,   // one sample per pixel centre, as every raster pass: lone sides span half a pixel
  Extent,  // thin triangles and open edges swept along the row, alpha cut-off edges found in
           // the texture, each sample's extent within its pixel kept and a lone side spanning
           // exactly it (compute interpolator; either shading)
};
std::string_view coverageName(Coverage c);  // "auto", "point", "extent"
std::optional<Coverage> parseCoverage(std::string_view name);

struct RenderOptions {
  Pipeline pipeline = Pipeline::Deferred;
  int width = 420;           // per view
  int height = 560;
  bool ssao = false;         // deferred (and epipolar acquisition) only
  bool specular = false;     // Blinn-Phong term
  // Epipolar, with specular: how it is evaluated, and piecewise's splits between the rail's
  // ends (1..kMaxSpecularSplits). Without specular neither has an effect.
  SpecularMode specularMode = SpecularMode::Fragment;
  int specularSplits = 4;
  bool depth = false;        // keep per-view depth for readback (EXR Z)
  int maxLayers = 10;        // epipolar: depth-peeling layers per source camera
  bool depthOffset = true;   // epipolar: extended depth offset delta = d s / (E - s)
  bool layerReduction = true;  // epipolar: peel last frame's non-empty layers, queries read late
  bool coalesce = true;        // epipolar: one quad per run of up to 16 pixels of one plane
  // epipolar dual, compute, single pass: what a source adds to the other's views is what the
  // other's layers lack, asked of them (false: estimated from its own layer, as peeling must)
  bool askNeighbour = true;
  Interpolator interpolator = Interpolator::Compute;  // epipolar: how the volume is filled

  Acquisition acquisition = Acquisition::Auto;  // epipolar: how source layers are acquired
  // Epipolar: where colour is shaded. Resolve needs the compute interpolator and has no
  // specular term yet (estimateFrame refuses both).
  Shading shading = Shading::Source;
  Coverage coverage = Coverage::Auto;  // epipolar: sub-pixel thin geometry in the sources
  // Hierarchical: split a range while its estimate exceeds holeThreshold percent of a view, up
  // to maxSourceViews source views (one depth layer each, as in the thesis).
  Heuristic heuristic = Heuristic::Reprojection;
  double holeThreshold = 0.5;
  int maxSourceViews = 6;
  // Epipolar: conservative visibility estimation (thesis 3.4.2): layer k + 1 keeps nothing behind
  // the pixels of layer k through which no camera of the rail can see past it.
  bool visibility = false;
  // Single-pass acquisition: most bytes its fragment-node buffer may take. A source whose
  // fragments do not fit is depth-peeled instead for that frame (counted, never truncated).
  std::uint64_t fragmentBudget = std::uint64_t{256} << 20;
  bool operator==(const RenderOptions&) const = default;  // every field (the daemon's frame reuse)
};

// Sets one option from a word as bench configurations and tests name them: an interpolator
// (`compute`, `geometry`), an acquisition (`peel`, `single-pass`), a shading (`resolve`), or
// `coalesce-off`, `layer-reduction-off`, `neighbour-layers-off`, `coverage=auto|point|extent`,
// `specular`, `visibility-on`, `visibility-off`, a
// heuristic (`erosion`, `reprojection`), `holes=P` (hole threshold, percent) or `sources=N` (most
// source views), `piecewise` (piecewise specular; turns specular on), `fragment` (per-fragment
// specular) or `splits=N` (piecewise specular's splits). False when the word is unknown.
bool applyOptionWord(RenderOptions& options, std::string_view word);

// The interpolator a frame really uses: compute when asked for and its Lines volume fits one
// storage buffer (GL_MAX_SHADER_STORAGE_BLOCK_SIZE, 128 MiB on llvmpipe: 48 views of 420x560 take
// 90 MiB), otherwise geometry. Reports say which (counter interpolator_compute).
struct RenderLimits;
Interpolator effectiveInterpolator(const RenderLimits& limits, const RenderOptions& options, int views);
// What Coverage::Auto means for a frame whose interpolator and shading are already effective, given
// how many of its triangles the sweep may take as thin (ResidentScene::thinTriangles) and how many
// have an alpha-masked material (ResidentScene::cutOffTriangles): with the compute interpolator
// (the only path that reads it) and without visibility estimation, extent always in the modes asked
// for accuracy: resolve shading (exact edges as well as exact texture, +2.5 dB on the main job for
// 8 % more frame time, +3.4 dB on the atrium rail, docs/BENCHMARKS.md (s)) and the hierarchical
// pipeline (+0.9 to +3.2 dB, SSIM 0.963 -> 0.983 on the pickets, for 39-85 % more frame time, (u));
// otherwise when either count is at least kAutoThinTriangles and a kAutoThinShare of the scene's
// triangles; point otherwise. Thin geometry: +2.5-2.7 dB on builtin:wires (11 % of its triangles)
// but +0.01-0.1 dB on DamagedHelmet and the pickets (4.5 and 3.2 %), docs/BENCHMARKS.md (j).
// Foliage: PineTree's alpha-masked cards (87 % of its triangles) lose three quarters of their holes
// and gain 5.5 dB for 52 % more frame time (docs/BENCHMARKS.md (n)). Elsewhere (dual, center) open
// edges and contours alone do not make it extent: +3.0 dB on the atrium for 29 % more, so auto
// keeps the speed there and extent is the switch for quality. Point and Extent stay as asked
// (estimateFrame refuses Extent where it cannot be).
inline constexpr std::uint64_t kAutoThinTriangles = 16;
inline constexpr double kAutoThinShare = 0.05;
bool coverageExtentApplies(const RenderOptions& effective);
Coverage resolveCoverage(const RenderOptions& effective, std::uint64_t thinTriangles,
                         std::uint64_t maskedTriangles, std::uint64_t sceneTriangles);

struct ContextInfo {
  std::string platform;  // "device" or "surfaceless"
  std::string vendor, renderer, version;
  // llvmpipe's threads pinned one per CPU (gl::pinnedPlacement; EPIVOL_PIN_THREADS=0: none).
  int pinnedThreads = 0;
};

// What the GL context allows, read once when it is created.
struct RenderLimits {
  int maxTextureSize = 0;        // GL_MAX_TEXTURE_SIZE: width and height of any texture
  int maxArrayLayers = 0;        // GL_MAX_ARRAY_TEXTURE_LAYERS
  int maxFramebufferLayers = 0;  // GL_MAX_FRAMEBUFFER_LAYERS
  std::uint64_t maxStorageBlockBytes = 0;  // GL_MAX_SHADER_STORAGE_BLOCK_SIZE: a Lines volume
  std::uint64_t maxTextureBufferTexels = 0;  // GL_MAX_TEXTURE_BUFFER_SIZE: its image view
  int softwareThreads = 0;  // a software rasterizer's threads (llvmpipe), 0 on a GPU
};

// What one frame and its readback cost, from the request alone (no GL call): the daemon checks
// it before it accepts a request, and renderFrame checks it before it allocates.
struct FrameCost {
  std::uint64_t gpuBytes = 0;   // view volume + pipeline targets + one readback target
  std::uint64_t hostBytes = 0;  // the images readView/readQuilt return: one view, or the quilt
  std::uint64_t volumeBytes = 0;
};

// Readback moves at most this many bytes per glReadPixels, and a quilt whose float target would
// be larger is assembled view by view (drivers fault on single transfers near 2 GiB).
inline constexpr std::uint64_t kDefaultReadbackPieceBytes = 64ull << 20;

// Checks a frame's shape against the context's limits and returns its cost. Throws
// epivol::Error with kind BadInput (a size below 1, a quilt that does not match the views) or
// TooLarge (beyond a GL limit), naming the value and the limit.
FrameCost estimateFrame(const RenderLimits& limits, const RenderOptions& options, int views,
                        const std::optional<QuiltLayout>& quilt = std::nullopt,
                        std::uint64_t readbackPieceBytes = kDefaultReadbackPieceBytes);

// What readNative adds to a frame: its host image (RGBA float, screenW x screenH) and its
// largest GPU strip target. Throws epivol::Error (TooLarge) for a panel beyond
// GL_MAX_TEXTURE_SIZE, as readNative does.
FrameCost estimateNative(const RenderLimits& limits, const Calibration& calibration,
                         std::uint64_t readbackPieceBytes = kDefaultReadbackPieceBytes);

// How the last frame's volume is read back (views, quilt or native image alike).
struct ReadOptions {
  // Refocus after render: the zero-parallax plane moves to this distance along the view axis.
  // Each view is shifted by its disparity at D relative to the rendered focus
  // (CameraRail::refocusShift; a parallel rail's focus is at infinity) and resampled linearly
  // as it is read; nothing is rendered again. Must be finite and > 0.
  std::optional<double> refocus;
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
    std::uint64_t readbackPieceBytes = kDefaultReadbackPieceBytes;  // see the constant
  };
  // Creates the headless context: EGL device platform first, EGL_MESA_platform_surfaceless as
  // fallback; requires OpenGL 4.3 core. Throws epivol::Error naming what is missing.
  explicit Renderer(const Options& options);
  Renderer() : Renderer(Options{}) {}
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  const ContextInfo& info() const;
  // GL errors raised so far on this renderer's context (tests assert none).
  std::uint64_t glErrors() const;
  const RenderLimits& limits() const;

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
  // options.refocus shears the volume as it is read (see ReadOptions).
  ImageF readView(int view, const ReadOptions& read = {});
  ImageF readQuilt(const QuiltLayout& layout, const ReadOptions& read = {});
  // The panel's native image (calibration.screenW x screenH, rows top-down, alpha 1): each
  // sub-pixel from the view the lenticules show there (interleaveView), interleaved on the GPU
  // from the volume, not from a quilt; drawn and read in strips of bounded size.
  ImageF readNative(const Calibration& calibration, const ReadOptions& read = {});

  // Called on this renderer's thread between the stages of a frame (after each depth-peeling
  // layer, each interpolated layer, the G-buffer, ...; on a software rasterizer once the stage's
  // work is done): the caller may wait there to let another context's work have the machine.
  // Stage times leave the wait out (wall clock); the frame's cpuMs includes it.
  void setBetweenStages(std::function<void()> hook);

  // Frees the view volume, the pipelines' targets and the readback target (the next frame
  // allocates them again), so a daemon returns to its idle footprint after a large request.
  // Resident scenes and compiled programs stay.
  void releaseFrameMemory();

  // The fill floor F0 (wall ms with glFinish, median of `repeats`): one trivial fragment per texel of a view
  // volume of views x width x height (RGBA16F, the volume's format), layered like multiview.
  // No pipeline can fill its output faster; benchmarks report pipeline time / F0. `fragments` is
  // what an occlusion query counted on the warm-up draw: the texels the floor really filled.
  struct FillFloor {
    double ms = 0;
    std::uint64_t fragments = 0;
  };
  FillFloor measureFillFloor(int width, int height, int views, int repeats = 5);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epivol
