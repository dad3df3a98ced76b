#include "Bench.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>

#include "Evaluation.h"
#include "Svg.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Renderer.h"
#include "epivol/Scene.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace epivol::bench {
namespace {

struct SceneSpec {
  std::string label, spec;
  int detail = 1;
};

SceneSpec parseSceneSpec(const std::string& s) {
  SceneSpec r;
  const auto at = s.rfind('@');
  r.spec = at == std::string::npos ? s : s.substr(0, at);
  if (at != std::string::npos) {
    try {
      r.detail = std::stoi(s.substr(at + 1));
    } catch (const std::exception&) {
      throw Error("--scenes: bad detail in '" + s + "'");
    }
  }
  // Real scenes are named after their folder when the file has a generic name (scene.gltf).
  const fs::path path(r.spec);
  r.label = path.stem() == "scene" ? path.parent_path().filename().string() : path.stem().string();
  if (r.spec.rfind("builtin:", 0) == 0) r.label = r.spec.substr(8) + "@" + std::to_string(r.detail);
  return r;
}

struct Row {
  std::string scene, pipeline;
  std::uint64_t triangles = 0;
  int width = 0, height = 0, views = 0;
  TimedRun run;
  double f0Ms = 0;
  bool hasQuality = false;
  QualityReport quality;
};


// A configuration is a pipeline with option words: `dual`, `dual/geometry`, `dual/compute`.
struct Config {
  std::string label;
  Pipeline pipeline;
  RenderOptions options;  // width and height are set per size
};

Config parseConfig(const std::string& spec, const RenderOptions& base) {
  Config c;
  c.options = base;
  c.label = spec;
  size_t start = 0;
  bool first = true;
  while (start <= spec.size()) {
    const size_t slash = spec.find('/', start);
    const std::string word = spec.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (first) {
      const auto p = parsePipeline(word);
      if (!p) throw Error("--pipelines: unknown pipeline '" + word + "' in '" + spec + "'");
      c.pipeline = *p;
      c.options.pipeline = *p;
      first = false;
    } else if (!applyOptionWord(c.options, word)) {
      throw Error("--pipelines: unknown option '" + word + "' in '" + spec + "'");
    }
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return c;
}

std::string today() {
  std::time_t t = std::time(nullptr);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%d", std::gmtime(&t));
  return b;
}

double medianOrNan(const std::vector<double>& v) { return v.empty() ? NAN : median(v); }

}  // namespace

int runBench(const BenchArgs& a) {
  std::vector<SceneSpec> scenes;
  for (const auto& s : a.scenes) scenes.push_back(parseSceneSpec(s));
  // Says which real scenes it found, so a sweep without them is never mistaken for a full one.
  if (!a.realScenes) {
    std::printf("real scenes: left out (--no-real-scenes)\n");
  } else if (!fs::exists(a.sharedScenes)) {
    std::printf("real scenes: none (no folder %s; --shared-scenes names it)\n", a.sharedScenes.c_str());
  } else {
    std::vector<std::string> found, missing;
    for (const char* rel : {"DamagedHelmet/glTF/DamagedHelmet.gltf", "StanfordBunny/bunny.gltf",
                            "PineTree/scene.gltf"}) {
      const fs::path path = fs::path(a.sharedScenes) / rel;
      if (fs::exists(path)) {
        scenes.push_back(parseSceneSpec(path.string()));
        found.push_back(path.string());
      } else {
        missing.push_back(path.string());
      }
    }
    std::string line = "real scenes: " + std::to_string(found.size()) + " found";
    for (const auto& f : found) line += " " + f;
    if (!missing.empty()) {
      line += "; missing";
      for (const auto& m : missing) line += " " + m;
    }
    std::printf("%s\n", line.c_str());
  }

  const auto ref = parsePipeline(a.reference);
  if (!ref || isEpipolar(*ref)) throw Error("--reference: must be deferred or multiview");
  if (a.frames < 1 || a.rounds < 1) throw Error("--frames and --rounds must be at least 1");
  const auto acquisition = parseAcquisition(a.acquisition);
  if (!acquisition) throw Error("--acquisition: unknown '" + a.acquisition + "' (auto, peel, single-pass)");
  if (a.visibility != "on" && a.visibility != "off")
    throw Error("--visibility: expected on or off, got '" + a.visibility + "'");
  RenderOptions base;  // the words of a configuration apply on top of --acquisition, --visibility
  base.acquisition = *acquisition;
  base.visibility = a.visibility == "on";
  std::vector<Config> pipelines;
  for (const auto& p : a.pipelines) pipelines.push_back(parseConfig(p, base));

  Renderer renderer;
  std::vector<Row> rows;
  const auto start = std::chrono::steady_clock::now();
  for (const auto& sc : scenes) {
    const SceneData data = loadSceneSpec(sc.spec, sc.detail);
    const auto id = renderer.makeResident(data);
    const auto tris = renderer.sceneStats(id).triangles;
    for (const auto& size : a.sizes) {
      const auto x = size.find('x');
      if (x == std::string::npos) throw Error("--sizes: expected WxH, got '" + size + "'");
      const int w = std::stoi(size.substr(0, x)), h = std::stoi(size.substr(x + 1));
      for (int n : a.views) {
        const CameraRail rail(defaultRailFor(data.worldBounds(), n, double(w) / h, data.viewHint));
        std::vector<Row> group(pipelines.size());
        for (int round = 0; round < a.rounds; ++round)
          for (size_t i = 0; i < pipelines.size(); ++i) {
            RenderOptions opt = pipelines[i].options;
            opt.width = w;
            opt.height = h;
            timeFrames(renderer, id, rail, opt, a.frames, group[i].run);
          }
        // Quality: every pipeline against the reference, views read back as 8-bit sRGB. A
        // configuration with specular is compared with the reference with specular (rendered
        // only when some configuration asks for it): against one without, the error would be
        // the highlights themselves, however well they were interpolated.
        auto referenceViews = [&](bool specular) {
          RenderOptions refOpt;
          refOpt.pipeline = *ref;
          refOpt.acquisition = *acquisition;  // only the epipolar pipelines below read it
          refOpt.width = w;
          refOpt.height = h;
          refOpt.specular = specular;
          renderer.renderFrame(id, rail, refOpt);
          return readViews8(renderer, n);
        };
        const auto refViews = referenceViews(false);
        const bool anySpecular = std::any_of(pipelines.begin(), pipelines.end(),
                                             [](const Config& c) { return c.options.specular; });
        const auto refViewsSpecular = anySpecular ? referenceViews(true) : std::vector<Image8>{};
        const double f0 = renderer.measureFillFloor(w, h, n).ms;
        for (size_t i = 0; i < pipelines.size(); ++i) {
          Row& r = group[i];
          r.scene = sc.label;
          r.pipeline = pipelines[i].label;
          r.triangles = tris;
          r.width = w;
          r.height = h;
          r.views = n;
          r.f0Ms = f0;
          if (pipelines[i].label != a.reference) {
            RenderOptions opt = pipelines[i].options;
            opt.width = w;
            opt.height = h;
            renderer.renderFrame(id, rail, opt);
            r.quality = evaluate(readViews8(renderer, n), opt.specular ? refViewsSpecular : refViews);
            r.hasQuality = true;
          }
          if (!a.quiet)
            std::fprintf(stderr, "%-14s %4dx%-4d %4d views  %-9s %9.2f ms  %s\n", sc.label.c_str(),
                         w, h, n, r.pipeline.c_str(), median(r.run.cpuMs),
                         r.hasQuality ? ("PSNR " + std::to_string(r.quality.psnr.mean).substr(0, 5) +
                                         " dB, SSIM " + std::to_string(r.quality.ssim.mean).substr(0, 6))
                                            .c_str()
                                      : "(reference)");
          rows.push_back(std::move(r));
        }
      }
    }
    renderer.release(id);
  }

  // Speed-up against the reference of the same configuration.
  auto refMedian = [&](const Row& r) -> double {
    for (const auto& o : rows)
      if (o.scene == r.scene && o.width == r.width && o.height == r.height && o.views == r.views &&
          o.pipeline == a.reference)
        return median(o.run.cpuMs);
    return NAN;
  };

  fs::create_directories(a.out);
  std::string csv =
      "scene,triangles,width,height,views,pipeline,frame_ms_median,frame_ms_min,frame_ms_max,"
      "gpu_ms_median,speedup_vs_reference,f0_ms,frame_over_f0,psnr_mean,psnr_min,ssim_mean,ssim_min,"
      "psnr_hvs_m_mean,hole_fraction_mean,layers,active_pixels,memory_bytes\n";
  json results = json::array();
  for (const auto& r : rows) {
    const double fm = median(r.run.cpuMs), sp = refMedian(r) / fm;
    const auto& last = r.run.last;
    auto counter = [&](const char* k) { return last.counters.count(k) ? last.counters.at(k) : 0.0; };
    char line[1024];
    std::snprintf(line, sizeof line,
                  "%s,%llu,%d,%d,%d,%s,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.2f,%.3f,%.3f,%.5f,%.5f,%.3f,%.5f,%g,%g,%llu\n",
                  r.scene.c_str(), static_cast<unsigned long long>(r.triangles), r.width, r.height,
                  r.views, r.pipeline.c_str(), fm,
                  *std::min_element(r.run.cpuMs.begin(), r.run.cpuMs.end()),
                  *std::max_element(r.run.cpuMs.begin(), r.run.cpuMs.end()), median(r.run.gpuMs), sp,
                  r.f0Ms, fm / r.f0Ms, r.hasQuality ? r.quality.psnr.mean : NAN,
                  r.hasQuality ? r.quality.psnr.min : NAN, r.hasQuality ? r.quality.ssim.mean : NAN,
                  r.hasQuality ? r.quality.ssim.min : NAN,
                  r.hasQuality ? r.quality.psnrHvsM.mean : NAN,
                  r.hasQuality ? r.quality.holes.mean : NAN, counter("layers"),
                  counter("active_pixels"),
                  static_cast<unsigned long long>(last.memoryBytes.count("total") ? last.memoryBytes.at("total") : 0));
    csv += line;
    json j = {{"scene", r.scene}, {"triangles", r.triangles}, {"width", r.width},
              {"height", r.height}, {"views", r.views}, {"pipeline", r.pipeline},
              {"frame_ms", statsJson(r.run.cpuMs)}, {"gpu_ms", statsJson(r.run.gpuMs)},
              {"speedup_vs_reference", std::isfinite(sp) ? json(sp) : json(nullptr)},
              {"f0_ms", r.f0Ms}, {"frame_over_f0", fm / r.f0Ms}, {"samples", r.run.cpuMs.size()}};
    json st = json::object();
    for (const auto& [k, v] : r.run.stagesMs) st[k] = medianOrNan(v);
    j["stages_ms"] = st;
    json mem = json::object();
    for (const auto& [k, v] : last.memoryBytes) mem[k] = v;
    j["memory_bytes"] = mem;
    json cnt = json::object();
    for (const auto& [k, v] : last.counters) cnt[k] = v;
    j["counters"] = cnt;
    if (r.hasQuality) j["quality"] = qualityJson(r.quality);
    results.push_back(j);
  }
  writeFileAtomic(fs::path(a.out) / "results.csv", csv);
  json doc = {{"date", today()},
              {"gl_renderer", renderer.info().renderer},
              {"gl_version", renderer.info().version},
              {"gl_pinned_threads", renderer.info().pinnedThreads},
              {"reference", a.reference},
              {"frames_per_round", a.frames},
              {"rounds", a.rounds},
              {"results", results}};
  writeFileAtomic(fs::path(a.out) / "results.json", doc.dump(1) + "\n");

  // Charts per scene and size: time and speed-up against views, the quality trace per view at
  // the largest view count; one speed-against-error scatter over every configuration.
  std::vector<Chart> charts;
  std::map<std::string, std::vector<const Row*>> byConfig;
  for (const auto& r : rows)
    byConfig[r.scene + " " + std::to_string(r.width) + "x" + std::to_string(r.height)].push_back(&r);
  for (const auto& [cfg, rs] : byConfig) {
    Chart time{cfg + ": frame time", "views", "frame ms (median)", {}, false, true};
    Chart speed{cfg + ": speed-up vs " + a.reference, "views", "x faster", {}};
    Chart trace{cfg + ": PSNR per view", "view index", "PSNR dB", {}};
    Chart ssim{cfg + ": SSIM per view", "view index", "SSIM", {}};
    int maxViews = 0;
    for (const Row* r : rs) maxViews = std::max(maxViews, r->views);
    for (const auto& p : a.pipelines) {
      Series t{p, {}}, s{p, {}}, q{p, {}}, ss{p, {}};
      for (const Row* r : rs) {
        if (r->pipeline != p) continue;
        const double fm = median(r->run.cpuMs);
        t.points.emplace_back(r->views, fm);
        s.points.emplace_back(r->views, refMedian(*r) / fm);
        if (r->views == maxViews && r->hasQuality)
          for (size_t v = 0; v < r->quality.perView.size(); ++v) {
            q.points.emplace_back(v, std::min(r->quality.perView[v].q.psnr_db, 60.0));
            ss.points.emplace_back(v, r->quality.perView[v].q.ssim);
          }
      }
      time.series.push_back(t);
      speed.series.push_back(s);
      if (!q.points.empty()) {
        trace.series.push_back(q);
        ssim.series.push_back(ss);
      }
    }
    charts.insert(charts.end(), {time, speed, trace, ssim});
  }
  Chart scatter{"speed against error, every configuration", "frame ms (median)",
                "mean PSNR dB vs reference", {}, true, false};
  for (const auto& p : a.pipelines) {
    Series s{p, {}, false};
    for (const auto& r : rows)
      if (r.pipeline == p && r.hasQuality) s.points.emplace_back(median(r.run.cpuMs), r.quality.psnr.mean);
    if (!s.points.empty()) scatter.series.push_back(s);
  }
  charts.push_back(scatter);
  writeFileAtomic(fs::path(a.out) / "report.svg",
            renderReport("Epivol benchmark, " + today() + ", " + renderer.info().renderer, charts));
  const double minutes =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / 60.0;
  std::printf("bench: %zu configurations in %.1f min; wrote %s/results.csv, results.json, report.svg\n",
              rows.size(), minutes, a.out.c_str());
  return 0;
}

}  // namespace epivol::bench
