// epivol: the offline CLI. Renders a camera rail's views of a scene without the daemon and
// writes a quilt (PNG/EXR), per-view images and a JSON report; `info` describes a scene.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "Assemble.h"
#include "Bench.h"
#include "CliOptions.h"
#include "Evaluation.h"
#include "Farm.h"
#include "FrameWriter.h"
#include "Sequence.h"
#include "epivol/Calibration.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Quilt.h"
#include "epivol/QuiltMetadata.h"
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
  cli::RailFlags rail;
  cli::ViewFlags view;
  cli::RenderFlags render;
  bool listDevices = false;
  std::string quilt, viewsOut, report;
  std::string reference, errorMaps;
  int frames = 1;
  std::uint64_t memoryBudget = 8ull << 30;
  bool quiet = false;
  seq::SequenceFlags seq;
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

double msSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// --view-range checked against the rail's N views; nullopt when not given.
std::optional<seq::Range> viewRangeFor(const RenderArgs& a, int n) {
  if (a.seq.viewRange.empty()) return std::nullopt;
  const seq::Range r = seq::parseRange("--view-range", a.seq.viewRange);
  if (r.last >= n)
    throw Error("--view-range: '" + a.seq.viewRange + "' goes past the last view (" +
                std::to_string(n - 1) + ") of the " + std::to_string(n) + "-view rail");
  if (!a.quilt.empty())
    throw Error("--view-range writes views, not a quilt: give --views-out DIR instead of --quilt "
                "and join the folders with `epivol assemble`");
  if (a.viewsOut.empty()) throw Error("--view-range needs --views-out DIR");
  return r;
}

void removeStaleTemps(const fs::path& output) {
  std::error_code ec;
  const fs::path dir = output.parent_path().empty() ? fs::path(".") : output.parent_path();
  if (!fs::is_directory(dir, ec)) return;
  const std::string prefix = output.filename().string() + ".tmp-";
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().starts_with(prefix)) fs::remove(e.path(), ec);
}

// Bounds of the scene over every frame of the whole sequence (not only --frame-range), so the
// default rail and near/far are the same whichever process renders a frame. Posed frames use
// the corners of each primitive's local box: cheap, and only a little loose.
Bounds sequenceBounds(const SceneData& scene, const Animation* anim, const seq::Range& frames,
                      double fps) {
  Bounds b = scene.worldBounds();
  if (!anim) return b;
  for (int f = frames.first; f <= frames.last; ++f) {
    const std::vector<glm::dmat4> worlds = poseInstances(scene, *anim, f / fps);
    for (std::size_t i = 0; i < scene.instances.size(); ++i) {
      const Primitive& p = scene.primitives[static_cast<std::size_t>(scene.instances[i].primitive)];
      for (int c = 0; c < 8; ++c) {
        const glm::dvec3 corner((c & 1) ? p.boundsMax.x : p.boundsMin.x,
                                (c & 2) ? p.boundsMax.y : p.boundsMin.y,
                                (c & 4) ? p.boundsMax.z : p.boundsMin.z);
        b.extend(glm::dvec3(worlds[i] * glm::dvec4(corner, 1.0)));
      }
    }
  }
  return b;
}

// A camera path and/or a glTF animation, one frame after another with the scene resident the
// whole time: per frame only the pose, the rail, the render and the writes.
// The quilt output of a render: its path (default <scene>.png when no other output is given,
// empty for none), extension checked and folder created, and its layout for n views.
QuiltLayout prepareQuilt(const RenderArgs& a, const std::string& sceneName, int n, glm::ivec2 size,
                         double aspect, std::string& quiltPath) {
  quiltPath = a.quilt;
  if (quiltPath.empty() && a.viewsOut.empty() && a.render.native.empty()) quiltPath = (fs::path("out") / (sceneName + ".png")).string();
  if (quiltPath.empty()) return {};
  const QuiltGrid grid =
      a.view.quiltGrid.empty() ? defaultQuiltGrid(n) : cli::parseGrid("--quilt-grid", a.view.quiltGrid);
  QuiltLayout layout = makeQuiltLayout(n, size.x, size.y, grid);
  layout.aspect = aspect;  // the display's: a device's aspect may differ from its tile's
  const auto ext = fs::path(quiltPath).extension().string();
  if (ext != ".png" && ext != ".exr") throw Error("--quilt: '" + quiltPath + "' must end in .png or .exr");
  if (const auto dir = fs::path(quiltPath).parent_path(); !dir.empty()) fs::create_directories(dir);
  return layout;
}

// --refocus as the renderer's read options, checked before anything renders.
ReadOptions readOptionsFor(const RenderArgs& a) { return ReadOptions{cli::refocusFromFlags(a.render)}; }

// --calibration and --native go together; the calibration is read and checked before the render.
std::optional<Calibration> calibrationFor(const RenderArgs& a) { return cli::calibrationFromFlags(a.render); }

int runSequence(const RenderArgs& a, const RenderOptions& opt, glm::ivec2 size, double aspect) {
  const auto t0 = std::chrono::steady_clock::now();
  const seq::SequenceFlags& sf = a.seq;
  if (a.frames != 1)
    throw Error("--frames repeats one rail for timing; a sequence renders each frame once (leave --frames out)");
  if (!a.reference.empty() || !a.errorMaps.empty())
    throw Error("--reference and --error-maps compare single frames; leave them out of a sequence");
  if (!a.render.native.empty() || !a.render.calibration.empty())
    throw Error("--native renders single frames for now; leave --native and --calibration out of a sequence");
  const ReadOptions read = readOptionsFor(a);
  std::optional<seq::CameraPath> path;
  if (!sf.sequence.empty()) path = seq::loadCameraPath(sf.sequence);
  SceneData scene = loadSceneSpec(a.scene, a.detail);
  const Animation* anim = sf.animated() ? &findAnimation(scene, sf.animation) : nullptr;
  const seq::Range all = seq::sequenceFrames(path, anim, sf.fps);
  seq::Range frames = all;
  if (!sf.frameRange.empty()) {
    frames = seq::parseRange("--frame-range", sf.frameRange);
    if (!all.contains(frames.first) || !all.contains(frames.last))
      throw Error("--frame-range: '" + sf.frameRange + "' is outside the sequence's frames " +
                  std::to_string(all.first) + ":" + std::to_string(all.last));
  }
  const Bounds bounds = sequenceBounds(scene, anim, all, sf.fps);
  const auto railAt = [&](int f) {
    if (!path) return CameraRail(cli::railFromFlags(a.rail, bounds, aspect, scene.viewHint));
    const seq::CameraPose pose = seq::poseAt(*path, f);
    return CameraRail(cli::railAtPose(a.rail, bounds, aspect, pose.camera, pose.target, pose.focus, pose.baseline));
  };
  // Every frame's rail is checked before the first render, so a bad keyframe fails at once.
  for (int f = frames.first; f <= frames.last; ++f) railAt(f);
  const int n = railAt(frames.first).views();
  const std::optional<seq::Range> viewRange = viewRangeFor(a, n);
  const seq::Range views = viewRange.value_or(seq::Range{0, n - 1});

  std::string quiltPath;
  const QuiltLayout layout = prepareQuilt(a, scene.name, n, size, aspect, quiltPath);
  const auto outputsOf = [&](int f) {
    std::vector<fs::path> out;
    if (!quiltPath.empty()) out.push_back(seq::numberedQuiltPath(quiltPath, f, layout));
    if (!a.viewsOut.empty())
      for (int v = views.first; v <= views.last; ++v) out.push_back(seq::viewPath(a.viewsOut, f, v));
    return out;
  };

  Renderer renderer;
  const auto sceneId = renderer.makeResident(scene);
  const double setupMs = msSince(t0);
  if (!a.quiet)
    spdlog::info("{}: frames {}..{} of {}..{}{}, {} views of {}x{}, pipeline {}, on {}", scene.name,
                 frames.first, frames.last, all.first, all.last,
                 anim ? fmt::format(", animation '{}' at {} fps", anim->name, sf.fps) : "", n,
                 size.x, size.y, a.pipeline, renderer.info().renderer);

  seq::FrameProgress progress(frames.count(), !a.quiet);
  std::vector<double> frameMs, renderMs, readMs;
  int skipped = 0;
  // Frame f is encoded and written while frame f + 1 renders; progress counts a frame once it is
  // read back and handed to the writer.
  seq::FrameWriter writer;
  for (int f = frames.first; f <= frames.last; ++f) {
    const auto tf = std::chrono::steady_clock::now();
    const std::vector<fs::path> outputs = outputsOf(f);
    // A quilt's sidecar is written after the quilt: a frame killed between the two is not done.
    const bool sidecarDone = quiltPath.empty() || fs::exists(quiltSidecarPath(outputs.front()));
    if (sf.resume && sidecarDone && std::all_of(outputs.begin(), outputs.end(), seq::outputComplete)) {
      ++skipped;
      progress.step(f, false);
      continue;
    }
    // A run killed mid-write leaves its temp file (writeFileAtomic's path.tmp-PID-N) behind.
    if (sf.resume) {
      for (const fs::path& o : outputs) removeStaleTemps(o);
      if (!quiltPath.empty()) removeStaleTemps(quiltSidecarPath(outputs.front()));
    }
    if (anim) renderer.setInstanceTransforms(sceneId, poseInstances(scene, *anim, f / sf.fps));
    const FrameStats st = renderer.renderFrame(sceneId, railAt(f), opt);
    const auto tw = std::chrono::steady_clock::now();
    std::vector<seq::FrameWriter::Item> items;
    std::size_t next = 0;
    if (!quiltPath.empty())
      items.push_back({outputs[next++], renderer.readQuilt(layout, read), opt.depth, quiltMetadata(layout)});
    if (!a.viewsOut.empty()) {
      fs::create_directories(outputs[next].parent_path());
      for (int v = views.first; v <= views.last; ++v) items.push_back({outputs[next++], renderer.readView(v, read), false});
    }
    readMs.push_back(msSince(tw));
    writer.submit(std::move(items));
    renderMs.push_back(st.cpuMs);
    frameMs.push_back(msSince(tf));
    progress.step(f, true);
  }
  writer.finish();
  const std::vector<double> writeMs = writer.writeMs();
  const double wallMs = msSince(t0);
  const int rendered = static_cast<int>(frameMs.size());
  const double frameMedian = rendered ? bench::median(frameMs) : 0.0;
  // The sequence's overhead: wall time over rendered frames x one steady frame (render and read
  // back, overlapped with the previous frame's encode and write), all measured in this run;
  // scene load, context, shader compilation and the last frame's write make it exceed 1.
  const double overhead = rendered ? wallMs / (rendered * frameMedian) : 0.0;
  std::printf("sequence: %d frames (%d rendered, %d skipped) in %.2f s; %.2f ms per frame (median; "
              "render %.2f, read back %.2f, encode + write %.2f beside the next render), %.3f frames/s; "
              "wall / (rendered x frame) = %.3f\n",
              frames.count(), rendered, skipped, wallMs / 1000.0, frameMedian,
              rendered ? bench::median(renderMs) : 0.0, rendered ? bench::median(readMs) : 0.0,
              writeMs.empty() ? 0.0 : bench::median(writeMs), rendered ? rendered * 1000.0 / wallMs : 0.0,
              overhead);
  if (!a.report.empty()) {
    json r;
    r["scene"] = {{"name", scene.name}, {"spec", a.scene}};
    r["views"] = n;
    r["view_range"] = {views.first, views.last};
    r["width"] = size.x;
    r["height"] = size.y;
    r["pipeline"] = a.pipeline;
    r["gl_renderer"] = renderer.info().renderer;
    r["gl_pinned_threads"] = renderer.info().pinnedThreads;
    r["frames"] = {{"first", frames.first}, {"last", frames.last}, {"rendered", rendered}, {"skipped", skipped}};
    if (anim) r["animation"] = {{"name", anim->name}, {"fps", sf.fps}};
    r["setup_ms"] = setupMs;
    r["wall_ms"] = wallMs;
    r["frame_ms"] = bench::statsJson(frameMs);
    r["render_ms"] = bench::statsJson(renderMs);
    r["read_ms"] = bench::statsJson(readMs);
    r["write_ms"] = bench::statsJson(writeMs);
    r["wall_over_frames"] = overhead;
    writeFileAtomic(a.report, r.dump(2) + "\n");
  }
  return 0;
}

int runRender(RenderArgs a) {
  if (a.listDevices) {
    std::printf("%s", cli::deviceTable().c_str());
    return 0;
  }
  // A preset fills what the flags leave out (size, views, grid, view cone); its display aspect
  // is the views' projection aspect and the quilt's.
  const protocol::DevicePreset* device = cli::deviceFromFlags(a.render);
  if (device) cli::applyDevice(*device, a.rail, a.view);
  const glm::ivec2 size = cli::viewSize(a.view);
  const double aspect = device ? device->aspect : static_cast<double>(size.x) / size.y;
  const auto pipeline = parsePipeline(a.pipeline);
  if (!pipeline) throw Error("--pipeline: unknown '" + a.pipeline + "' (deferred, multiview, center, dual, hierarchical)");
  if (a.frames < 1) throw Error("--frames: must be at least 1");
  RenderOptions opt;
  opt.pipeline = *pipeline;
  opt.width = size.x;
  opt.height = size.y;
  cli::applyRenderFlags(a.render, opt);
  if (a.seq.isSequence()) return runSequence(a, opt, size, aspect);
  if (!a.seq.frameRange.empty()) throw Error("--frame-range needs --sequence or --animation");

  const auto tLoad = std::chrono::steady_clock::now();
  SceneData scene = loadSceneSpec(a.scene, a.detail);
  const CameraRail rail(cli::railFromFlags(a.rail, scene.worldBounds(), aspect, scene.viewHint));
  const int n = rail.views();
  const std::optional<seq::Range> viewRange = viewRangeFor(a, n);
  const seq::Range written = viewRange.value_or(seq::Range{0, n - 1});

  std::string quiltPath;
  const QuiltLayout layout = prepareQuilt(a, scene.name, n, size, aspect, quiltPath);
  const ReadOptions read = readOptionsFor(a);
  const std::optional<Calibration> calibration = calibrationFor(a);
  if (calibration && viewRange) throw Error("--native needs every view: leave --view-range out");

  // --resume on one frame (a farm task's view range, say): nothing to do when every output is whole.
  if (a.seq.resume) {
    if (!a.reference.empty() || !a.report.empty())
      throw Error("--resume skips the render, so it cannot go with --reference or --report");
    bool whole = (quiltPath.empty() || seq::outputComplete(withQuiltSuffix(quiltPath, layout))) &&
                 (a.render.native.empty() || seq::outputComplete(a.render.native));
    for (int v = written.first; v <= written.last && whole && !a.viewsOut.empty(); ++v)
      whole = seq::outputComplete(seq::viewPath(a.viewsOut, std::nullopt, v));
    if (whole) {
      std::printf("resume: every output is already there; nothing rendered\n");
      return 0;
    }
  }

  Renderer renderer;
  // Checked before anything is allocated for the frame: the context's limits (the renderer's
  // cost model throws TooLarge naming the limit), then the memory the frame and its readback
  // need; with llvmpipe both live in host memory.
  FrameCost cost = estimateFrame(renderer.limits(), opt, n,
                                 quiltPath.empty() ? std::nullopt : std::optional<QuiltLayout>(layout));
  if (calibration) {  // the native image on the host (RGBA float) and its GPU strip target
    const FrameCost native = estimateNative(renderer.limits(), *calibration);
    cost.gpuBytes += native.gpuBytes;
    cost.hostBytes += native.hostBytes;
  }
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

  // Read-back times, encode and write excluded (what --refocus adds is measured here): wall and
  // process CPU ms (all of llvmpipe's threads: steady when other processes share the cores).
  // With --frames K > 1, medians of K reads after a warm-up read (shader compilation, target
  // allocation), as for the frames; otherwise the one read, warm-up included.
  json readbackJson = json::object();
  const auto timedRead = [&](const char* what, auto&& read) {
    ImageF img;
    std::vector<double> wall, cpu;
    for (int k = 0; k < (a.frames > 1 ? a.frames + 1 : 1); ++k) {
      const auto t = std::chrono::steady_clock::now();
      const std::clock_t c = std::clock();
      img = read();
      if (a.frames > 1 && k == 0) continue;
      cpu.push_back(1e3 * static_cast<double>(std::clock() - c) / CLOCKS_PER_SEC);
      wall.push_back(msSince(t));
    }
    readbackJson[what] = {{"wall_ms", bench::median(wall)}, {"process_cpu_ms", bench::median(cpu)}};
    return img;
  };
  if (!quiltPath.empty()) {
    const fs::path out = withQuiltSuffix(quiltPath, layout);
    if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
    writeQuilt(out, timedRead("quilt", [&] { return renderer.readQuilt(layout, read); }), quiltMetadata(layout), opt.depth);
    if (!a.quiet) spdlog::info("wrote quilt {} ({}x{}, {}x{} tiles)", out.string(), layout.width,
                               layout.height, layout.cols, layout.rows);
  }
  if (calibration) {
    const fs::path out = a.render.native;
    if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
    writeImage(out, timedRead("native", [&] { return renderer.readNative(*calibration, read); }));
    if (!a.quiet) spdlog::info("wrote native panel image {} ({}x{})", out.string(), calibration->screenW,
                               calibration->screenH);
  }
  if (!a.viewsOut.empty()) {
    fs::create_directories(a.viewsOut);
    Progress vp("writing", written.count(), !a.quiet && written.count() > 8);
    double viewsMs = 0;
    for (int v = written.first; v <= written.last; ++v) {
      const auto t = std::chrono::steady_clock::now();
      const ImageF img = renderer.readView(v, read);
      viewsMs += msSince(t);
      writeImage(seq::viewPath(a.viewsOut, std::nullopt, v), img);
      vp.step(v - written.first + 1);
    }
    readbackJson["views"] = {{"wall_ms", viewsMs}};
    if (!a.quiet) spdlog::info("wrote views {}..{} of {} to {}", written.first, written.last, n, a.viewsOut);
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
    r["gl_pinned_threads"] = renderer.info().pinnedThreads;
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
    r["readback_ms"] = readbackJson;
    r["refocus"] = a.render.refocus ? json(*a.render.refocus) : json(nullptr);
    if (calibration)
      r["native"] = {{"file", a.render.native}, {"calibration", a.render.calibration},
                     {"width", calibration->screenW}, {"height", calibration->screenH}};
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
                    {"visibility", opt.visibility},
                    {"spec_mode", specularModeName(opt.specularMode)},
                    {"spec_splits", opt.specularSplits},
                    {"interpolator", interpolatorName(opt.interpolator)},
                    {"acquisition", a.render.acquisition}, {"shading", shadingName(opt.shading)},
                    {"coverage", coverageName(opt.coverage)},
                    {"fragment_budget_bytes", opt.fragmentBudget},
                    {"device", a.render.device.empty() ? json(nullptr) : json(a.render.device)}};
    const std::string text = r.dump(2) + "\n";
    writeFileAtomic(a.report, text);
  }
  return 0;
}

std::string describe(const QuiltMetadata& q) {
  char text[160];
  std::snprintf(text, sizeof text, "%dx%d tiles, %d views, aspect %.6g, invertViews %s, focus %g, zoom %g",
                q.viewX, q.viewY, q.viewTotal, q.aspect, q.invertViews ? "true" : "false", q.focus,
                q.zoom);
  return text;
}

// What a quilt file says about itself: its name, its sidecar, its EXR attributes, and whether
// they agree with each other and with the image's size. Exit 1 when none says anything or two
// disagree on the grid or aspect.
int runQuiltInfo(const fs::path& file) {
  if (!fs::exists(file)) throw Error("--quilt: no file " + file.string());
  const Bytes bytes = readFile(file);
  const bool exr = fs::path(file).extension() == ".exr";
  const ImageF image = exr ? decodeExr(bytes) : fromSrgb8(decodePng(bytes));
  std::printf("quilt      %s (%dx%d%s)\n", file.c_str(), image.width, image.height,
              image.hasDepth() ? ", with Z" : "");
  std::vector<std::pair<std::string, QuiltMetadata>> found;
  if (const auto name = parseQuiltSuffix(file)) {
    found.emplace_back("name", *name);
    std::printf("name       %s (the name cannot say how many tiles are empty)\n", describe(*name).c_str());
  } else {
    std::printf("name       no _qs{cols}x{rows}a{aspect} suffix\n");
  }
  const fs::path sidecar = quiltSidecarPath(file);
  if (fs::exists(sidecar)) {
    const Bytes text = readFile(sidecar);
    const QuiltMetadata q = parseQuiltSidecar(std::string(text.begin(), text.end()), sidecar.string());
    found.emplace_back("sidecar", q);
    std::printf("sidecar    %s: %s\n", sidecar.c_str(), describe(q).c_str());
  } else {
    std::printf("sidecar    none (%s)\n", sidecar.c_str());
  }
  if (exr) {
    if (const auto q = readExrQuiltMetadata(bytes)) {
      found.emplace_back("exr", *q);
      std::printf("exr        %s\n", describe(*q).c_str());
    } else {
      std::printf("exr        no quilt_settings attributes\n");
    }
  }
  if (found.empty()) {
    std::fprintf(stderr, "epivol: error: %s carries no quilt metadata\n", file.c_str());
    return 1;
  }
  bool agree = true;
  const QuiltMetadata& first = found.front().second;
  for (const auto& [where, q] : found) {
    const bool same = q.viewX == first.viewX && q.viewY == first.viewY &&
                      std::abs(q.aspect - first.aspect) < 5e-5 * first.aspect;
    if (!same) {
      std::printf("mismatch   %s says %s, %s says %s\n", found.front().first.c_str(),
                  describe(first).c_str(), where.c_str(), describe(q).c_str());
      agree = false;
    }
  }
  if (image.width % first.viewX != 0 || image.height % first.viewY != 0) {
    std::printf("mismatch   %dx%d pixels do not split into %dx%d tiles\n", image.width,
                image.height, first.viewX, first.viewY);
    agree = false;
  }
  if (!agree) return 1;
  std::printf("tiles      %dx%d pixels each; %s agree\n", image.width / first.viewX,
              image.height / first.viewY, found.size() > 1 ? "all sources" : "one source, it fits");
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
  app.add_flag("--list-devices", ra.listDevices, "Print the display presets of render --device and exit");
  auto* render = app.add_subcommand("render", "Render all views of a camera rail (the default command)");
  render->add_option("--scene", ra.scene, "Scene: a .gltf/.glb path, or builtin:atrium (default), builtin:pickets, builtin:highlights, builtin:wires, builtin:louvres, builtin:cube");
  render->add_option("--detail", ra.detail, "Detail level of builtin scenes, 0..4 (default 1)");
  render->add_option("--pipeline", ra.pipeline, "dual (default: epipolar from the two end cameras), center, hierarchical (the ends, then "
                    "midpoints while --heuristic predicts holes), deferred, multiview");
  cli::addRailFlags(*render, ra.rail);
  cli::addViewFlags(*render, ra.view);
  cli::addRenderFlags(*render, ra.render);
  render->add_flag("--list-devices", ra.listDevices, "Print the display presets of --device and exit");
  render->add_option("--quilt", ra.quilt,
                     "Quilt file, .png (8-bit sRGB) or .exr (half linear); _qs{C}x{R}a{aspect} is "
                     "appended when absent (default out/<scene>.png when no other output is given)");
  render->add_option("--views-out", ra.viewsOut, "Folder for view_000.png ... (view 0 leftmost)");
  render->add_option("--frames", ra.frames, "Timed frames after one warm-up; timings are medians (default 1)");
  render->add_option("--report", ra.report,
                     "Write a JSON report of timings (frames, read-backs), memory and settings");
  render->add_option("--reference", ra.reference,
                     "Also render with this brute-force pipeline (deferred or multiview) and report "
                     "PSNR, SSIM, PSNR-HVS-M and MSE per view against it");
  render->add_option("--error-maps", ra.errorMaps, "With --reference: write |test - reference| x4 per view here");
  render->add_option("--memory-budget", ra.memoryBudget,
                     "Bytes the frame and its readback may need (GPU + host); larger renders are "
                     "refused before they start (default 8GiB)")
      ->transform(CLI::AsSizeValue(false));
  render->add_flag("--quiet", ra.quiet, "Print only the timing line");
  seq::addSequenceFlags(*render, ra.seq);

  assemble::Args aa;
  auto* assembleCmd = app.add_subcommand(
      "assemble", "Join folders of view_NNN.png/.exr (full-rail indices) into one quilt, checking none is missing or twice");
  assembleCmd->add_option("dirs", aa.dirs, "Folders of view files")->required();
  assembleCmd->add_option("--quilt", aa.quilt, "Quilt file (.png or .exr); _qs{C}x{R}a{aspect} is appended when absent")->required();
  assembleCmd->add_option("--quilt-grid", aa.quiltGrid, "Quilt grid CxR (default from N)");
  assembleCmd->add_option("--views", aa.views, "Expected view count N (default: highest index + 1)");
  assembleCmd->add_option("--frame", aa.frame, "Number the quilt as this frame of a sequence (seq_0012_qs...)");
  assembleCmd->add_flag("--depth", aa.depth, "EXR quilt: keep Z when every view has it");
  assembleCmd->add_flag("--quiet", aa.quiet, "No summary line");

  farm::SlurmArgs fa;
  auto* farmCmd = app.add_subcommand("farm", "Write render-farm jobs for a render")->require_subcommand(1);
  auto* slurm = farmCmd->add_subcommand(
      "slurm", "Write a Slurm job array (each task a frame or view range, --resume) and a collect job, and print the sbatch lines");
  slurm->add_option("--out", fa.out, "Job folder for render.sbatch, assemble.sbatch, submit.sh and logs/")->required();
  slurm->add_option("--tasks", fa.tasks, "Array tasks (default 4)");
  slurm->add_option("--split", fa.split, "frames (a sequence's frame ranges) or views (view ranges, then assemble) (default frames)");
  slurm->add_option("--gpus", fa.gpus, "GPUs per task: --gres=gpu:N (default 0: none asked)");
  slurm->add_option("--cpus-per-task", fa.cpusPerTask, "--cpus-per-task of each render task");
  slurm->add_option("--partition", fa.partition, "Slurm partition");
  slurm->add_option("--account", fa.account, "Slurm account");
  slurm->add_option("--time", fa.time, "Time limit per task, e.g. 02:00:00");
  slurm->add_option("--mem", fa.mem, "Memory per task, e.g. 16G");
  slurm->add_option("--epivol", fa.epivol, "epivol binary on the nodes (default: this one)");
  slurm->add_option("--name", fa.name, "Job name (default epivol)");
  slurm->add_option("render_args", fa.renderArgs, "After --: the `epivol render` arguments");

  std::string infoScene = "builtin:atrium";
  int infoDetail = 1;
  std::string infoQuilt;
  auto* info = app.add_subcommand(
      "info", "Print a scene's triangles, bounds, materials and GPU bytes, or (--quilt) a quilt's metadata");
  info->add_option("--quilt", infoQuilt,
                   "A quilt file: print its grid and aspect from its name, its sidecar .json and its EXR attributes");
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
                       "Epipolar source acquisition for every epipolar pipeline: auto (default), peel or single-pass");
  benchCmd->add_option("--visibility", ba.visibility,
                       "Epipolar conservative visibility estimation for every epipolar pipeline, on|off "
                       "(default off; a configuration's word visibility-on or visibility-off overrides it)");
  benchCmd->add_option("--reference", ba.reference, "Reference pipeline for speed-up and quality (default deferred)");
  benchCmd->add_option("--shared-scenes", ba.sharedScenes,
                       "Folder of the real scenes, added when present (default ../shared/scenes)");
  benchCmd->add_flag("!--no-real-scenes", ba.realScenes, "Leave out the real scenes");
  benchCmd->add_option("--frames", ba.frames, "Timed frames per round after a warm-up (default 3)");
  benchCmd->add_option("--rounds", ba.rounds, "Interleaved rounds A B A B (default 2)");
  benchCmd->add_option("--out", ba.out, "Output folder for results.csv, results.json, report.svg (default out/bench)");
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
    if (info->parsed()) return infoQuilt.empty() ? runInfo(infoScene, infoDetail) : runQuiltInfo(infoQuilt);
    if (benchCmd->parsed()) return bench::runBench(ba);
    if (assembleCmd->parsed()) {
      assemble::run(aa);
      return 0;
    }
    if (slurm->parsed()) {
      for (const std::string& line : farm::writeSlurmJob(fa)) std::printf("%s\n", line.c_str());
      return 0;
    }
    return runRender(ra);  // no subcommand: render with every default
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epivol: error: %s\n", e.what());
    return 1;
  }
}
