#include "CliOptions.h"

#include <algorithm>
#include <cmath>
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
  app.add_option("--size", f.size, "Size of one view, WxH (default 420x560: Looking Glass Portrait)");
  app.add_option("--quilt-grid", f.quiltGrid, "Quilt grid CxR (default from N, e.g. 48 -> 8x6)");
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
