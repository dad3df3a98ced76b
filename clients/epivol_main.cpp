// epivol: the offline CLI. Renders a camera rail's views of a scene without the daemon and
// writes a quilt (PNG/EXR), per-view images and a JSON report; `info` describes a scene.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "Bench.h"
#include "CliOptions.h"
#include "Evaluation.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Quilt.h"
#include "epivol/Renderer.h"
#include "epivol/Scene.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace epivol {
namespace {

struct RenderArgs {
  std::string scene = "builtin:atrium";
  int detail = 1;
  std::string pipeline = "dual";
  std::string acquisition = "peel";
  double fragmentBudgetMiB = 256;
  cli::RailFlags rail;
  cli::ViewFlags view;
  std::string ssao = "off", specular = "off", depthOffset = "on", layerReduction = "on", coalesce = "on";
  std::string interpolator = "compute";
  bool depth = false;
  int maxLayers = 10;
  std::string quilt, viewsOut, report;
  std::string reference, errorMaps;
  int frames = 1;
  std::uint64_t memoryBudget = 8ull << 30;
  bool quiet = false;
};

// A one-line progress bar on stderr, only when stderr is a terminal.
class Progress {
 public:
  Progress(std::string label, int total, bool enabled)
      : label_(std::move(label)), total_(total), enabled_(enabled && isatty(STDERR_FILENO)) {}
  void step(int done) {
    if (!enabled_) return;
    const int width = 30;
    const int filled = total_ ? done * width / total_ : width;
    std::fprintf(stderr, "\r%-12s [%s%s] %d/%d", label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), done, total_);
    if (done == total_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  std::string label_;
  int total_;
  bool enabled_;
};

int runRender(const RenderArgs& a) {
  const glm::ivec2 size = cli::parseSize("--size", a.view.size);
  const auto pipeline = parsePipeline(a.pipeline);
  if (!pipeline) throw Error("--pipeline: unknown '" + a.pipeline + "' (deferred, multiview, center, dual)");
  if (a.frames < 1) throw Error("--frames: must be at least 1");
  RenderOptions opt;
  opt.pipeline = *pipeline;
  opt.width = size.x;
  opt.height = size.y;
  opt.ssao = cli::parseOnOff("--ssao", a.ssao);
  opt.specular = cli::parseOnOff("--specular", a.specular);
  opt.depthOffset = cli::parseOnOff("--depth-offset", a.depthOffset);
  opt.layerReduction = cli::parseOnOff("--layer-reduction", a.layerReduction);
  opt.coalesce = cli::parseOnOff("--coalesce", a.coalesce);
  const auto interpolator = parseInterpolator(a.interpolator);
  if (!interpolator) throw Error("--interpolator: unknown '" + a.interpolator + "' (compute, geometry)");
  opt.interpolator = *interpolator;
  opt.depth = a.depth;
  opt.maxLayers = a.maxLayers;
  const auto acquisition = parseAcquisition(a.acquisition);
  if (!acquisition) throw Error("--acquisition: unknown '" + a.acquisition + "' (peel, single-pass)");
  opt.acquisition = *acquisition;
  if (!(a.fragmentBudgetMiB >= 0)) throw Error("--fragment-budget: must be >= 0 MiB");
  opt.fragmentBudget = static_cast<std::uint64_t>(a.fragmentBudgetMiB * 1048576.0);

  const auto tLoad = std::chrono::steady_clock::now();
  SceneData scene = loadSceneSpec(a.scene, a.detail);
  const double aspect = static_cast<double>(size.x) / size.y;
  const CameraRail rail(cli::railFromFlags(a.rail, scene.worldBounds(), aspect, scene.viewHint));
  const int n = rail.views();

  std::string quiltPath = a.quilt;
  if (quiltPath.empty() && a.viewsOut.empty()) quiltPath = scene.name + ".png";
  QuiltLayout layout;
  if (!quiltPath.empty()) {
    const QuiltGrid grid =
        a.view.quiltGrid.empty() ? defaultQuiltGrid(n) : cli::parseGrid("--quilt-grid", a.view.quiltGrid);
    layout = makeQuiltLayout(n, size.x, size.y, grid);
    const auto ext = fs::path(quiltPath).extension().string();
    if (ext != ".png" && ext != ".exr") throw Error("--quilt: '" + quiltPath + "' must end in .png or .exr");
  }

  Renderer renderer;
  // Checked before anything is allocated for the frame: the context's limits (the renderer's
  // cost model throws TooLarge naming the limit), then the memory the frame and its readback
  // need; with llvmpipe both live in host memory.
  const FrameCost cost = estimateFrame(renderer.limits(), opt, n,
                                       quiltPath.empty() ? std::nullopt
                                                         : std::optional<QuiltLayout>(layout));
  if (cost.gpuBytes + cost.hostBytes > a.memoryBudget)
    throw Error("render memory too large: needed " + std::to_string(cost.gpuBytes + cost.hostBytes) +
                    " bytes, limit " + std::to_string(a.memoryBudget) + " bytes (--memory-budget)",
                ErrorKind::TooLarge);
  const auto sceneId = renderer.makeResident(scene);
  const SceneStats sstats = renderer.sceneStats(sceneId);
  const double setupMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tLoad).count();
  if (!a.quiet)
    spdlog::info("{}: {} triangles, {} views of {}x{}, pipeline {}, on {}", sstats.name,
                 sstats.triangles, n, size.x, size.y, a.pipeline, renderer.info().renderer);

  // One warm-up frame (program compilation, allocation), then the timed frames.
  std::optional<Pipeline> reference;
  if (!a.reference.empty()) {
    reference = parsePipeline(a.reference);
    if (!reference || isEpipolar(*reference))
      throw Error("--reference: '" + a.reference + "' is not a reference pipeline (deferred, multiview)");
  }
  if (!a.errorMaps.empty() && !reference) throw Error("--error-maps needs --reference");
  bench::TimedRun run;
  renderer.renderFrame(sceneId, rail, opt);
  Progress progress("rendering", a.frames, !a.quiet && a.frames > 1);
  for (int f = 0; f < a.frames; ++f) {
    run.add(renderer.renderFrame(sceneId, rail, opt));
    progress.step(f + 1);
  }
  const FrameStats& last = run.last;
  const auto& cpu = run.cpuMs;
  const auto& gpu = run.gpuMs;
  const auto& stages = run.stagesMs;

  if (!quiltPath.empty()) {
    const fs::path out = withQuiltSuffix(quiltPath, layout);
    writeImage(out, renderer.readQuilt(layout), a.depth);
    if (!a.quiet) spdlog::info("wrote quilt {} ({}x{}, {}x{} tiles)", out.string(), layout.width,
                               layout.height, layout.cols, layout.rows);
  }
  if (!a.viewsOut.empty()) {
    fs::create_directories(a.viewsOut);
    Progress vp("writing", n, !a.quiet && n > 8);
    for (int v = 0; v < n; ++v) {
      char name[32];
      std::snprintf(name, sizeof name, "view_%03d.png", v);
      writeImage(fs::path(a.viewsOut) / name, renderer.readView(v));
      vp.step(v + 1);
    }
    if (!a.quiet) spdlog::info("wrote {} views to {}", n, a.viewsOut);
  }

  // The reference renders after every output of the pipeline under test has been read back.
  json referenceJson, qualityJson;
  if (reference) {
    const std::vector<Image8> tested = bench::readViews8(renderer, n);
    RenderOptions refOpt = opt;
    refOpt.pipeline = *reference;
    bench::TimedRun refRun;
    bench::timeFrames(renderer, sceneId, rail, refOpt, a.frames, refRun);
    const std::vector<Image8> ref = bench::readViews8(renderer, n);
    const bench::QualityReport q = bench::evaluate(tested, ref);
    referenceJson = {{"pipeline", a.reference}, {"frame_ms", bench::statsJson(refRun.cpuMs)},
                     {"gpu_ms", bench::statsJson(refRun.gpuMs)}};
    qualityJson = bench::qualityJson(q);
    std::printf("quality vs %s: PSNR mean %.2f dB (min %.2f), SSIM mean %.4f (min %.4f), "
                "PSNR-HVS-M mean %.2f dB, holes %.3f %%; reference %.2f ms per frame\n",
                a.reference.c_str(), q.psnr.mean, q.psnr.min, q.ssim.mean, q.ssim.min,
                q.psnrHvsM.mean, 100.0 * q.holes.mean, bench::median(refRun.cpuMs));
    if (!a.errorMaps.empty()) {
      fs::create_directories(a.errorMaps);
      for (int v = 0; v < n; ++v) {
        char name[32];
        std::snprintf(name, sizeof name, "error_%03d.png", v);
        writeFileAtomic(fs::path(a.errorMaps) / name, encodePng(absoluteErrorMap(tested[v], ref[v], 4.0)));
      }
    }
  }

  const double frameMedian = bench::median(cpu);
  std::printf("%s: %d views of %dx%d in %.2f ms per frame (median of %d; GPU %.2f ms; %.3f ms per view)\n",
              a.pipeline.c_str(), n, size.x, size.y, frameMedian, a.frames, bench::median(gpu),
              frameMedian / n);

  if (!a.report.empty()) {
    json r;
    r["scene"] = {{"name", sstats.name}, {"triangles", sstats.triangles}, {"spec", a.scene}};
    r["views"] = n;
    r["width"] = size.x;
    r["height"] = size.y;
    r["pipeline"] = a.pipeline;
    r["gl_renderer"] = renderer.info().renderer;
    r["gl_platform"] = renderer.info().platform;
    r["frames"] = a.frames;
    r["frame_ms"] = bench::statsJson(cpu);
    r["gpu_ms"] = bench::statsJson(gpu);
    json st = json::object();
    for (const auto& [name, v] : stages) st[name] = bench::median(v);
    r["stages_ms"] = st;
    json mem = json::object();
    for (const auto& [k, v] : last.memoryBytes) mem[k] = v;
    r["memory_bytes"] = mem;
    json counters = json::object();
    for (const auto& [k, v] : last.counters) counters[k] = v;
    r["counters"] = counters;
    r["setup_ms"] = setupMs;
    if (reference) {
      r["reference"] = referenceJson;
      r["quality"] = qualityJson;
    }
    const auto& p = rail.params();
    r["rail"] = {{"center", {p.center.x, p.center.y, p.center.z}},
                 {"target", {p.target.x, p.target.y, p.target.z}},
                 {"up", {p.up.x, p.up.y, p.up.z}},
                 {"baseline", p.baseline},
                 {"fov_deg", p.fovDeg},
                 {"near", p.nearPlane},
                 {"far", p.farPlane},
                 {"focus", p.focus ? json(*p.focus) : json(nullptr)}};
    r["options"] = {{"ssao", opt.ssao}, {"specular", opt.specular}, {"depth", opt.depth},
                    {"max_layers", opt.maxLayers}, {"depth_offset", opt.depthOffset},
                    {"layer_reduction", opt.layerReduction}, {"coalesce", opt.coalesce},
                    {"interpolator", interpolatorName(opt.interpolator)},
                    {"acquisition", a.acquisition}, {"fragment_budget_bytes", opt.fragmentBudget}};
    const std::string text = r.dump(2) + "\n";
    writeFileAtomic(a.report, text);
  }
  return 0;
}

int runInfo(const std::string& spec, int detail) {
  SceneData scene = loadSceneSpec(spec, detail);
  const Bounds b = scene.worldBounds();
  Renderer renderer;
  const SceneStats s = renderer.sceneStats(renderer.makeResident(scene));
  std::printf("scene      %s\n", s.name.c_str());
  std::printf("triangles  %llu\n", static_cast<unsigned long long>(s.triangles));
  std::printf("bounds     min (%g, %g, %g) max (%g, %g, %g)\n", b.min.x, b.min.y, b.min.z,
              b.max.x, b.max.y, b.max.z);
  std::printf("materials  %d\n", s.materials);
  std::printf("textures   %d\n", s.textures);
  std::printf("gpu bytes  %llu\n", static_cast<unsigned long long>(s.gpuBytes));
  std::printf("renderer   %s\n", renderer.info().renderer.c_str());
  return 0;
}

}  // namespace
}  // namespace epivol

int main(int argc, char** argv) {
  using namespace epivol;
  CLI::App app{"epivol: render the many views of a light-field display by epipolar interpolation"};
  app.require_subcommand(0, 1);
  std::string logLevel = "info";
  app.add_option("--log-level", logLevel, "trace, debug, info, warn, error (default info)");

  RenderArgs ra;
  auto* render = app.add_subcommand("render", "Render all views of a camera rail (the default command)");
  render->add_option("--scene", ra.scene, "Scene: a .gltf/.glb path, or builtin:atrium (default), builtin:cube");
  render->add_option("--detail", ra.detail, "Detail level of builtin scenes, 0..4 (default 1)");
  render->add_option("--pipeline", ra.pipeline, "dual (default: epipolar from the two end cameras), center, deferred, multiview");
  cli::addRailFlags(*render, ra.rail);
  cli::addViewFlags(*render, ra.view);
  render->add_option("--ssao", ra.ssao, "Screen-space ambient occlusion on|off (default off)");
  render->add_option("--specular", ra.specular, "Blinn-Phong specular term on|off (default off)");
  render->add_flag("--depth", ra.depth, "Add a Z channel to EXR output");
  render->add_option("--max-layers", ra.maxLayers, "Epipolar: depth-peeling layers per source camera (default 10)");
  render->add_option("--acquisition", ra.acquisition,
                     "Epipolar: source layers by depth peeling (peel, default: one geometry pass per "
                     "layer) or single-pass (one pass into per-pixel fragment lists, then a resolve)");
  render->add_option("--fragment-budget", ra.fragmentBudgetMiB,
                     "Epipolar single-pass: most MiB for fragment nodes; a source that needs more is "
                     "peeled for that frame (default 256)");
  render->add_option("--depth-offset", ra.depthOffset, "Epipolar: extended depth offset on|off (default on)");
  render->add_option("--coalesce", ra.coalesce,
                     "Epipolar: draw runs of up to 16 pixels of one plane as one quad, on|off (default on)");
  render->add_option("--interpolator", ra.interpolator,
                     "Epipolar: compute (default: one workgroup per epipolar plane resolves spans per "
                     "view) or geometry (quads from a geometry shader, rasterized; the reference path)");
  render->add_option("--layer-reduction", ra.layerReduction,
                     "Epipolar: from the second frame of an unchanged request, peel only the layers the "
                     "last frame found non-empty and read occlusion queries a frame late, on|off (default on)");
  render->add_option("--quilt", ra.quilt,
                     "Quilt file, .png (8-bit sRGB) or .exr (half linear); _qs{C}x{R}a{aspect} is "
                     "appended when absent (default <scene>.png when no other output is given)");
  render->add_option("--views-out", ra.viewsOut, "Folder for view_000.png ... (view 0 leftmost)");
  render->add_option("--frames", ra.frames, "Timed frames after one warm-up; timings are medians (default 1)");
  render->add_option("--report", ra.report, "Write a JSON report of timings, memory and settings");
  render->add_option("--reference", ra.reference,
                     "Also render with this brute-force pipeline (deferred or multiview) and report "
                     "PSNR, SSIM, PSNR-HVS-M and MSE per view against it");
  render->add_option("--error-maps", ra.errorMaps, "With --reference: write |test - reference| x4 per view here");
  render->add_option("--memory-budget", ra.memoryBudget,
                     "Bytes the frame and its readback may need (GPU + host); larger renders are "
                     "refused before they start (default 8GiB)")
      ->transform(CLI::AsSizeValue(false));
  render->add_flag("--quiet", ra.quiet, "Print only the timing line");

  std::string infoScene = "builtin:atrium";
  int infoDetail = 1;
  auto* info = app.add_subcommand("info", "Print a scene's triangles, bounds, materials and GPU bytes");
  info->add_option("--scene", infoScene, "Scene: a .gltf/.glb path or builtin:NAME");
  info->add_option("--detail", infoDetail, "Detail level of builtin scenes, 0..4");

  bench::BenchArgs ba;
  auto* benchCmd = app.add_subcommand(
      "bench", "Speed-versus-error sweep: pipelines x views x scenes x sizes, interleaved, with quality vs the reference");
  benchCmd->add_option("--scenes", ba.scenes, "Scenes, SPEC[@detail] (default builtin:atrium@1 builtin:atrium@2)");
  benchCmd->add_option("--pipelines", ba.pipelines, "Pipelines (default deferred multiview center dual)");
  benchCmd->add_option("--views", ba.views, "View counts (default 2 10 25 50 75 100)");
  benchCmd->add_option("--sizes", ba.sizes, "View sizes WxH (default 256x256)");
  benchCmd->add_option("--acquisition", ba.acquisition,
                       "Epipolar source acquisition for every epipolar pipeline: peel (default) or single-pass");
  benchCmd->add_option("--reference", ba.reference, "Reference pipeline for speed-up and quality (default deferred)");
  benchCmd->add_option("--shared-scenes", ba.sharedScenes,
                       "Folder of the real scenes, added when present (default ../shared/scenes)");
  benchCmd->add_flag("!--no-real-scenes", ba.realScenes, "Leave out the real scenes");
  benchCmd->add_option("--frames", ba.frames, "Timed frames per round after a warm-up (default 3)");
  benchCmd->add_option("--rounds", ba.rounds, "Interleaved rounds A B A B (default 2)");
  benchCmd->add_option("--out", ba.out, "Output folder for results.csv, results.json, report.svg (default bench-out)");
  benchCmd->add_flag("--quiet", ba.quiet, "No per-configuration lines");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    spdlog::set_level(spdlog::level::from_str(logLevel));
    spdlog::set_default_logger(spdlog::stderr_color_mt("epivol"));
    spdlog::set_level(spdlog::level::from_str(logLevel));
    if (info->parsed()) return runInfo(infoScene, infoDetail);
    if (benchCmd->parsed()) return bench::runBench(ba);
    return runRender(ra);  // no subcommand: render with every default
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epivol: error: %s\n", e.what());
    return 1;
  }
}
