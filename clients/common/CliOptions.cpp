#include "CliOptions.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "epivol/Error.h"

namespace epivol::cli {
namespace {

double parseNumber(const std::string& flag, const std::string& part, const std::string& text) {
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(part, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != part.size() || part.empty() || !std::isfinite(v))
    throw Error(flag + ": '" + text + "' is not a list of finite numbers");
  return v;
}

std::pair<int, int> parsePair(const std::string& flag, const std::string& text,
                              const char* shape) {
  const auto x = text.find_first_of("xX");
  auto bad = [&] { return Error(flag + ": expected " + shape + ", got '" + text + "'"); };
  if (x == std::string::npos) throw bad();
  try {
    size_t u1 = 0, u2 = 0;
    const std::string a = text.substr(0, x), b = text.substr(x + 1);
    const long va = std::stol(a, &u1), vb = std::stol(b, &u2);
    if (u1 != a.size() || u2 != b.size() || va < 1 || vb < 1 || va > 1 << 20 || vb > 1 << 20)
      throw bad();
    return {static_cast<int>(va), static_cast<int>(vb)};
  } catch (const Error&) {
    throw;
  } catch (const std::exception&) {
    throw bad();
  }
}

}  // namespace

glm::dvec3 parseVec3(const std::string& flag, const std::string& text) {
  std::vector<std::string> parts;
  std::stringstream ss(text);
  std::string p;
  while (std::getline(ss, p, ',')) parts.push_back(p);
  if (parts.size() != 3) throw Error(flag + ": expected X,Y,Z, got '" + text + "'");
  return {parseNumber(flag, parts[0], text), parseNumber(flag, parts[1], text),
          parseNumber(flag, parts[2], text)};
}

glm::ivec2 parseSize(const std::string& flag, const std::string& text) {
  auto [w, h] = parsePair(flag, text, "WxH with positive integers, e.g. 420x560");
  return {w, h};
}

QuiltGrid parseGrid(const std::string& flag, const std::string& text) {
  auto [c, r] = parsePair(flag, text, "CxR with positive integers, e.g. 8x6");
  return {c, r};
}

bool parseOnOff(const std::string& flag, const std::string& text) {
  if (text == "on" || text == "true" || text == "1") return true;
  if (text == "off" || text == "false" || text == "0") return false;
  throw Error(flag + ": expected on or off, got '" + text + "'");
}

void addRailFlags(CLI::App& app, RailFlags& f) {
  app.add_option("--camera", f.camera, "Rail centre X,Y,Z (default: frames the scene)");
  app.add_option("--target", f.target, "Point looked at, X,Y,Z; view direction d = normalize(target - camera)");
  app.add_option("--up", f.up, "Up vector X,Y,Z (default 0,1,0); right r = normalize(cross(d, up))");
  app.add_option("--views", f.views, "Number of views N along the rail (default 48)");
  app.add_option("--baseline", f.baseline,
                 "Distance between the leftmost and rightmost camera; camera i sits at "
                 "centre + (i/(N-1) - 0.5) * B * r");
  app.add_option("--fov", f.fov, "Vertical field of view in degrees (default 40); aspect = width/height");
  app.add_option("--near", f.nearPlane, "Near plane distance (default: from the scene bounds)");
  app.add_option("--far", f.farPlane, "Far plane distance (default: from the scene bounds)");
  app.add_option("--focus", f.focus,
                 "Zero-parallax distance D along d: off-axis frusta so points at D project to the "
                 "same pixel in every view (Looking Glass model); default: parallel cameras");
  app.add_option("--view-cone", f.viewCone,
                 "View cone in degrees (needs --focus): sets baseline = 2 D tan(cone/2)");
}

void addViewFlags(CLI::App& app, ViewFlags& f) {
  app.add_option("--size", f.size,
                 "Size of one view, WxH (default: the --device's tile, else 420x560: Looking Glass "
                 "Portrait)");
  app.add_option("--quilt-grid", f.quiltGrid,
                 "Quilt grid CxR (default: the --device's, else from N, e.g. 48 -> 8x6)");
}

void addRenderFlags(CLI::App& app, RenderFlags& f) {
  app.add_option("--device", f.device,
                 "Display preset (--list-devices): its view size, views, quilt grid, aspect and, "
                 "with --focus, view cone; explicit flags override it");
  app.add_option("--ssao", f.ssao, "Screen-space ambient occlusion on|off (default off)");
  app.add_option("--specular", f.specular, "Blinn-Phong specular term on|off (default off)");
  app.add_option("--spec-mode", f.specMode,
                 "Epipolar, with --specular on: fragment (default: per output texel at its own "
                 "view) or piecewise (thesis 3.5: per source sample at the rail's ends and "
                 "--spec-splits views between, one at its highlight's peak, linear in between; "
                 "compute interpolator only)");
  app.add_option("--spec-splits", f.specSplits,
                 "Piecewise specular: splits between the rail's ends, 1..32 (default 4)");
  app.add_flag("--depth", f.depth, "Add a Z channel to EXR output");
  app.add_option("--max-layers", f.maxLayers,
                 "Epipolar: depth-peeling layers per source camera, 1..64 (default 10)");
  app.add_option("--acquisition", f.acquisition,
                 "Epipolar: source layers by depth peeling (peel: one geometry pass per layer), "
                 "single-pass (one pass into per-pixel fragment lists, then a resolve) or auto "
                 "(default: single-pass, unless the last frame of the same request had one layer "
                 "per source)");
  app.add_option("--fragment-budget", f.fragmentBudgetMiB,
                 "Epipolar single-pass: most MiB for fragment nodes; a source that needs more is "
                 "peeled for that frame (default 256)");
  app.add_option("--depth-offset", f.depthOffset,
                 "Epipolar: extended depth offset on|off (default on)");
  app.add_option("--coalesce", f.coalesce,
                 "Epipolar: draw runs of up to 16 pixels of one plane as one quad, on|off (default on)");
  app.add_option("--coverage", f.coverage,
                 "Epipolar: sub-pixel thin geometry in the sources: point (each pixel centre, as "
                 "any raster pass), extent (thin triangles, silhouettes and alpha-masked edges "
                 "swept along the row, each sample's extent in its pixel kept; compute "
                 "interpolator) or auto (default: extent where it applies and the shading is "
                 "resolve, the pipeline hierarchical or the scene has thin or alpha-masked "
                 "triangles)");
  app.add_option("--visibility", f.visibility,
                 "Epipolar: conservative visibility estimation: deeper layers keep nothing behind "
                 "source pixels through which no camera of the rail can see, on|off (default off)");
  app.add_option("--interpolator", f.interpolator,
                 "Epipolar: compute (default: one workgroup per epipolar plane resolves spans per "
                 "view) or geometry (quads from a geometry shader, rasterized; the reference path)");
  app.add_option("--shading", f.shading,
                 "Epipolar, compute interpolator: source (default: shaded at the source pixels, "
                 "colour interpolated) or resolve (texture coordinates interpolated, each output "
                 "texel shaded from its texture: sharper fine texture, and with --coverage auto exact "
                 "edges; slower; no specular yet)");
  app.add_option("--heuristic", f.heuristic,
                 "Hierarchical: how a range's holes are predicted: reprojection (default: both ends "
                 "moved into the middle view, disocclusions counted) or erosion (the thesis's: depth "
                 "edges swept over the range)");
  app.add_option("--hole-threshold", f.holeThreshold,
                 "Hierarchical: split a range of views while its predicted holes exceed this "
                 "percentage of a view (default 0.5)");
  app.add_option("--max-source-views", f.maxSourceViews,
                 "Hierarchical: at most this many source views, 2..64 (default 6)");
  app.add_option("--layer-reduction", f.layerReduction,
                 "Epipolar: from the second frame of an unchanged request, peel only the layers the "
                 "last frame found non-empty and read occlusion queries a frame late, on|off (default on)");
  app.add_option("--native", f.native,
                 "Lenticular panel image (.png or .exr) of --calibration's screenW x screenH, "
                 "interleaved on the GPU from the views (docs/DISPLAYS.md)");
  app.add_option("--calibration", f.calibration,
                 "The panel's calibration JSON in the vendor's format ({\"pitch\": {\"value\": ..}, "
                 "slope, center, DPI, screenW, screenH, flipImageX, invView, viewCone})");
  app.add_option("--refocus", f.refocus,
                 "Move the zero-parallax plane to distance D after the render, without rendering "
                 "again: views are sheared by their disparity at D as they are read (quilt, views, native)");
}

std::optional<double> refocusFromFlags(const RenderFlags& f) {
  if (f.refocus && !(std::isfinite(*f.refocus) && *f.refocus > 0))
    throw Error("--refocus: the distance must be finite and > 0 (got " + std::to_string(*f.refocus) + ")");
  return f.refocus;
}

std::optional<Calibration> calibrationFromFlags(const RenderFlags& f) {
  if (f.native.empty() != f.calibration.empty())
    throw Error(f.native.empty() ? "--calibration needs --native FILE.png (the panel image it is for)"
                                 : "--native needs --calibration CAL.json (the panel's calibration)");
  if (f.native.empty()) return std::nullopt;
  const auto ext = std::filesystem::path(f.native).extension().string();
  if (ext != ".png" && ext != ".exr") throw Error("--native: '" + f.native + "' must end in .png or .exr");
  return loadCalibration(f.calibration);
}

// Parsed with the wire's names (the renderer's are the same words), so the reference client
// needs no renderer library for them.
protocol::RenderSettings renderSettings(const RenderFlags& f) {
  protocol::RenderSettings s;
  s.ssao = parseOnOff("--ssao", f.ssao);
  s.specular = parseOnOff("--specular", f.specular);
  s.depthOffset = parseOnOff("--depth-offset", f.depthOffset);
  s.layerReduction = parseOnOff("--layer-reduction", f.layerReduction);
  s.coalesce = parseOnOff("--coalesce", f.coalesce);
  const auto interpolator = protocol::parseInterpolator(f.interpolator);
  if (!interpolator) throw Error("--interpolator: unknown '" + f.interpolator + "' (compute, geometry)");
  s.interpolator = *interpolator;
  s.depth = f.depth;
  if (f.maxLayers < 1 || f.maxLayers > 64)
    throw Error("--max-layers: must be in 1..64 (got " + std::to_string(f.maxLayers) + ")");
  s.maxLayers = f.maxLayers;
  const auto acquisition = protocol::parseAcquisition(f.acquisition);
  if (!acquisition) throw Error("--acquisition: unknown '" + f.acquisition + "' (auto, peel, single-pass)");
  s.acquisition = *acquisition;
  const auto shading = protocol::parseShading(f.shading);
  if (!shading) throw Error("--shading: unknown '" + f.shading + "' (source, resolve)");
  s.shading = *shading;
  const auto coverage = protocol::parseCoverage(f.coverage);
  if (!coverage) throw Error("--coverage: unknown '" + f.coverage + "' (auto, point, extent)");
  s.coverage = *coverage;
  const auto heuristic = protocol::parseHeuristic(f.heuristic);
  if (!heuristic) throw Error("--heuristic: unknown '" + f.heuristic + "' (reprojection, erosion)");
  s.heuristic = *heuristic;
  if (!(f.holeThreshold >= 0 && f.holeThreshold <= 100))
    throw Error("--hole-threshold: must be a percentage in [0, 100] (got " + std::to_string(f.holeThreshold) + ")");
  s.holeThreshold = f.holeThreshold;
  if (f.maxSourceViews < 2 || f.maxSourceViews > 64)
    throw Error("--max-source-views: must be in 2..64 (got " + std::to_string(f.maxSourceViews) + ")");
  s.maxSourceViews = f.maxSourceViews;
  if (!(f.fragmentBudgetMiB >= 0 && f.fragmentBudgetMiB <= 1 << 20))
    throw Error("--fragment-budget: must be in [0, 1048576] MiB");
  s.fragmentBudgetMiB = f.fragmentBudgetMiB;
  s.visibility = parseOnOff("--visibility", f.visibility);
  const auto specMode = protocol::parseSpecMode(f.specMode);
  if (!specMode) throw Error("--spec-mode: unknown '" + f.specMode + "' (fragment, piecewise)");
  s.specMode = *specMode;
  // Explicit rather than implied: piecewise says how the specular term is evaluated, so asking
  // for it without the term is more likely a forgotten flag than a wish.
  if (s.specMode == protocol::SpecMode::Piecewise && !s.specular)
    throw Error("--spec-mode piecewise needs --specular on");
  if (f.specSplits) {
    if (s.specMode != protocol::SpecMode::Piecewise)
      throw Error("--spec-splits is for --spec-mode piecewise (got --spec-mode " + f.specMode + ")");
    if (*f.specSplits < 1 || *f.specSplits > protocol::kMaxSpecSplits)
      throw Error("--spec-splits: must be in 1.." + std::to_string(protocol::kMaxSpecSplits) +
                  " (got " + std::to_string(*f.specSplits) + ")");
    s.specSplits = *f.specSplits;
  }
  return s;
}

void applyRenderFlags(const RenderFlags& f, RenderOptions& opt) {
  const protocol::RenderSettings s = renderSettings(f);
  opt.ssao = s.ssao;
  opt.specular = s.specular;
  opt.depth = s.depth;
  opt.maxLayers = s.maxLayers;
  opt.depthOffset = s.depthOffset;
  opt.layerReduction = s.layerReduction;
  opt.coalesce = s.coalesce;
  opt.interpolator = s.interpolator == protocol::Interpolator::Geometry ? Interpolator::Geometry
                                                                        : Interpolator::Compute;
  opt.acquisition = s.acquisition == protocol::Acquisition::SinglePass ? Acquisition::SinglePass
                    : s.acquisition == protocol::Acquisition::Peel       ? Acquisition::Peel
                                                                         : Acquisition::Auto;
  opt.shading = s.shading == protocol::Shading::Resolve ? Shading::Resolve : Shading::Source;
  opt.coverage = s.coverage == protocol::Coverage::Extent  ? Coverage::Extent
                 : s.coverage == protocol::Coverage::Point ? Coverage::Point
                                                           : Coverage::Auto;
  opt.heuristic = s.heuristic == protocol::Heuristic::Erosion ? Heuristic::Erosion : Heuristic::Reprojection;
  opt.holeThreshold = s.holeThreshold;
  opt.maxSourceViews = s.maxSourceViews;
  opt.fragmentBudget = static_cast<std::uint64_t>(s.fragmentBudgetMiB * 1048576.0);
  opt.visibility = s.visibility;
  opt.specularMode = s.specMode == protocol::SpecMode::Piecewise ? SpecularMode::Piecewise : SpecularMode::Fragment;
  opt.specularSplits = s.specSplits;
}

const protocol::DevicePreset* deviceFromFlags(const RenderFlags& f) {
  if (f.device.empty()) return nullptr;
  if (const protocol::DevicePreset* d = protocol::findDevice(f.device)) return d;
  throw Error("--device: unknown '" + f.device + "' (" + std::string(protocol::deviceNameList()) +
              "; --list-devices describes them)");
}

void applyDevice(const protocol::DevicePreset& d, RailFlags& rail, ViewFlags& view) {
  if (view.size.empty()) view.size = std::to_string(d.tileWidth) + "x" + std::to_string(d.tileHeight);
  if (!rail.views) rail.views = d.views;
  if (view.quiltGrid.empty() && d.cols * d.rows >= *rail.views)
    view.quiltGrid = std::to_string(d.cols) + "x" + std::to_string(d.rows);
  if (rail.focus && !rail.baseline && !rail.viewCone) rail.viewCone = d.viewConeDeg;
}

glm::ivec2 viewSize(const ViewFlags& view) {
  return parseSize("--size", view.size.empty() ? std::string(kDefaultSize) : view.size);
}

std::string deviceTable() {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof line, "%-14s %-46s %-6s %-10s %-6s %-7s %-5s %s\n", "name", "display",
                "grid", "tile", "views", "aspect", "cone", "quilt");
  out << line;
  for (const protocol::DevicePreset& d : protocol::devicePresets()) {
    const std::string grid = std::to_string(d.cols) + "x" + std::to_string(d.rows);
    const std::string tile = std::to_string(d.tileWidth) + "x" + std::to_string(d.tileHeight);
    const std::string quilt = std::to_string(d.cols * d.tileWidth) + "x" +
                              std::to_string(d.rows * d.tileHeight) + " (vendor " +
                              std::to_string(d.quiltWidth) + "x" + std::to_string(d.quiltHeight) + ")";
    std::snprintf(line, sizeof line, "%-14s %-46s %-6s %-10s %-6d %-7.4g %-5g %s\n",
                  std::string(d.name).c_str(), std::string(d.label).c_str(), grid.c_str(),
                  tile.c_str(), d.views, d.aspect, d.viewConeDeg, quilt.c_str());
    out << line;
  }
  return out.str();
}

RailParams railFromFlags(const RailFlags& f, const Bounds& bounds, double aspect,
                         const std::optional<ViewHint>& hint) {
  const int views = f.views.value_or(48);
  if (views < 1) throw Error("--views: must be at least 1 (got " + std::to_string(views) + ")");
  RailParams p = defaultRailFor(bounds, views, aspect, hint);
  if (!f.camera.empty()) p.center = parseVec3("--camera", f.camera);
  if (!f.target.empty()) p.target = parseVec3("--target", f.target);
  if (!f.up.empty()) p.up = parseVec3("--up", f.up);
  if (f.fov) p.fovDeg = *f.fov;
  if (!f.camera.empty() || !f.target.empty()) {
    bracketDepthRange(p, bounds);
    p.baseline = defaultBaseline(p);
  }
  if (f.nearPlane) p.nearPlane = *f.nearPlane;
  if (f.farPlane) p.farPlane = *f.farPlane;
  if (f.baseline) p.baseline = *f.baseline;
  p.focus = f.focus;
  if (f.viewCone) {
    if (!f.focus) throw Error("--view-cone needs --focus");
    if (f.baseline) throw Error("--view-cone and --baseline both set the baseline: give one");
    p.baseline = baselineFromViewCone(*f.focus, *f.viewCone);
  }
  validateRail(p);
  return p;
}

RailParams railAtPose(const RailFlags& flags, const Bounds& bounds, double aspect,
                      const glm::dvec3& camera, const glm::dvec3& target,
                      std::optional<double> focus, std::optional<double> baseline) {
  RailFlags f = flags;
  f.camera.clear();
  f.target.clear();
  if (focus) f.focus = focus;
  if (baseline) {
    f.baseline = baseline;
    f.viewCone.reset();
  }
  RailParams p = railFromFlags(f, bounds, aspect);
  p.center = camera;
  p.target = target;
  bracketDepthRange(p, bounds);
  p.baseline = defaultBaseline(p);
  if (f.nearPlane) p.nearPlane = *f.nearPlane;
  if (f.farPlane) p.farPlane = *f.farPlane;
  if (f.baseline) p.baseline = *f.baseline;
  if (f.viewCone) p.baseline = baselineFromViewCone(*f.focus, *f.viewCone);
  validateRail(p);
  return p;
}

}  // namespace epivol::cli
