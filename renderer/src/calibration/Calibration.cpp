#include "epivol/Calibration.h"

#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>

#include "epivol/Error.h"

namespace epivol {
namespace {

[[noreturn]] void bad(const std::string& field, const std::string& why) {
  throw Error("calibration: field '" + field + "' " + why, ErrorKind::BadInput);
}

std::string shown(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The vendor writes every field as {"value": number}.
std::optional<double> number(const nlohmann::json& j, const std::string& field, bool required) {
  const auto it = j.find(field);
  if (it == j.end()) {
    if (required) bad(field, "is missing (expected {\"value\": number})");
    return std::nullopt;
  }
  if (!it->is_object() || !it->contains("value"))
    bad(field, "must be an object {\"value\": number}, got " + it->dump());
  const nlohmann::json& v = (*it)["value"];
  if (!v.is_number()) bad(field, "must have a numeric \"value\", got " + v.dump());
  const double d = v.get<double>();
  if (!std::isfinite(d)) bad(field, "must be finite");
  return d;
}

int wholeSize(const nlohmann::json& j, const std::string& field) {
  const double v = *number(j, field, true);
  if (v != std::floor(v) || v < 1 || v > 16384)
    bad(field, "must be a whole number of pixels in 1..16384 (got " + shown(v) + ")");
  return static_cast<int>(v);
}

bool flag(const nlohmann::json& j, const std::string& field) {
  const double v = *number(j, field, true);
  if (v != 0 && v != 1) bad(field, "must be 0 or 1 (got " + shown(v) + ")");
  return v == 1;
}

// fract(a) in 2^-32 units, rounded; 1.0 wraps to 0 as uint32 arithmetic does.
std::uint32_t fixedFraction(double a) {
  const double f = a - std::floor(a);
  return static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(f * 4294967296.0)));
}

}  // namespace

Calibration parseCalibration(std::string_view text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(std::string("calibration: not valid JSON: ") + e.what(), ErrorKind::BadInput);
  }
  if (!j.is_object()) throw Error("calibration: the top level must be a JSON object", ErrorKind::BadInput);
  Calibration c;
  c.pitch = *number(j, "pitch", true);
  if (!(c.pitch > 0)) bad("pitch", "must be > 0 lenticules per inch (got " + shown(c.pitch) + ")");
  c.slope = *number(j, "slope", true);
  if (c.slope == 0) bad("slope", "must not be 0 (the tilt is screenH / (screenW * slope))");
  c.center = *number(j, "center", true);
  c.dpi = *number(j, "DPI", true);
  if (!(c.dpi > 0)) bad("DPI", "must be > 0 (got " + shown(c.dpi) + ")");
  c.screenW = wholeSize(j, "screenW");
  c.screenH = wholeSize(j, "screenH");
  c.flipImageX = flag(j, "flipImageX");
  c.invView = flag(j, "invView");
  c.viewCone = number(j, "viewCone", false);
  if (c.viewCone && !(*c.viewCone > 0 && *c.viewCone < 180))
    bad("viewCone", "must be in (0, 180) degrees (got " + shown(*c.viewCone) + ")");
  return c;
}

InterleaveShape interleaveShape(const Calibration& c) {
  InterleaveShape s;
  const double screenInches = c.screenW / c.dpi;
  s.pitch = c.pitch * screenInches * std::cos(std::atan(1.0 / c.slope));
  s.tilt = c.screenH / (c.screenW * c.slope) * (c.flipImageX ? -1.0 : 1.0);
  s.subp = 1.0 / (3.0 * c.screenW);
  return s;
}

InterleavePhase interleavePhase(const Calibration& c) {
  const InterleaveShape s = interleaveShape(c);
  // (u + i subp) pitch = (3 x + i + 1.5) pitch / (3 W);  v tilt pitch = (y + 0.5) tilt pitch / H.
  const double perSub = s.pitch * s.subp;
  const double perRow = s.tilt * s.pitch / c.screenH;
  InterleavePhase p;
  p.perSubpixel = fixedFraction(perSub);
  p.perRow = fixedFraction(perRow);
  p.origin = fixedFraction(1.5 * perSub + 0.5 * perRow - c.center);
  return p;
}

int interleaveView(const Calibration& c, const InterleavePhase& p, int views, int x, int y, int channel) {
  const std::uint32_t s = static_cast<std::uint32_t>(3 * x + channel);
  const std::uint32_t phase = s * p.perSubpixel + static_cast<std::uint32_t>(y) * p.perRow + p.origin;
  const int v = static_cast<int>((static_cast<std::uint64_t>(phase) * static_cast<std::uint32_t>(views)) >> 32);
  return c.invView ? views - 1 - v : v;
}

int interleaveTexel(int panelPixel, int panelSize, int viewSize, bool mirror) {
  const int t = static_cast<int>((2ll * panelPixel + 1) * viewSize / (2ll * panelSize));
  return mirror ? viewSize - 1 - t : t;
}

}  // namespace epivol
