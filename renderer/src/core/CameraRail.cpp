#include "epivol/CameraRail.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "epivol/Error.h"

namespace epivol {
namespace {

bool finite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

void require(bool ok, const std::string& what) {
  if (!ok) throw Error("camera rail: " + what);
}

}  // namespace

void validateRail(const RailParams& p) {
  require(finite(p.center), "center must be finite");
  require(finite(p.target), "target must be finite");
  require(finite(p.up), "up must be finite");
  require(p.views >= 1, "views must be at least 1 (got " + std::to_string(p.views) + ")");
  require(std::isfinite(p.baseline) && p.baseline >= 0,
          "baseline must be finite and >= 0 (got " + std::to_string(p.baseline) + ")");
  require(std::isfinite(p.fovDeg) && p.fovDeg > 0 && p.fovDeg < 180,
          "fov must be in (0, 180) degrees (got " + std::to_string(p.fovDeg) + ")");
  require(std::isfinite(p.aspect) && p.aspect > 0, "aspect must be positive");
  require(std::isfinite(p.nearPlane) && p.nearPlane > 0,
          "near must be > 0 (got " + std::to_string(p.nearPlane) + ")");
  require(std::isfinite(p.farPlane) && p.farPlane > p.nearPlane,
          "far must be finite and greater than near (near " + std::to_string(p.nearPlane) +
              ", far " + std::to_string(p.farPlane) + ")");
  const glm::dvec3 d = p.target - p.center;
  const double len = glm::length(d);
  require(len > 0 && std::isfinite(len), "target must differ from center");
  const double upLen = glm::length(p.up);
  require(upLen > 0, "up must not be zero");
  const double s = glm::length(glm::cross(d / len, p.up / upLen));
  require(s > 1e-9, "up must not be parallel to the view direction");
  if (p.focus)
    require(std::isfinite(*p.focus) && *p.focus > 0,
            "focus must be finite and > 0 (got " + std::to_string(*p.focus) + ")");
}

double baselineFromViewCone(double focus, double coneDeg) {
  if (!(std::isfinite(coneDeg) && coneDeg > 0 && coneDeg < 180))
    throw Error("camera rail: view cone must be in (0, 180) degrees (got " +
                std::to_string(coneDeg) + ")");
  if (!(std::isfinite(focus) && focus > 0))
    throw Error("camera rail: view cone needs a focus distance > 0");
  return 2.0 * focus * std::tan(glm::radians(coneDeg) * 0.5);
}

void bracketDepthRange(RailParams& p, const Bounds& bounds) {
  if (bounds.empty) return;
  const glm::dvec3 d = glm::normalize(p.target - p.center);
  double zmin = INFINITY, zmax = 0;
  for (int i = 0; i < 8; ++i) {
    const glm::dvec3 c((i & 1) ? bounds.max.x : bounds.min.x, (i & 2) ? bounds.max.y : bounds.min.y,
                       (i & 4) ? bounds.max.z : bounds.min.z);
    const double z = glm::dot(c - p.center, d);
    zmin = std::min(zmin, z);
    zmax = std::max(zmax, z);
  }
  if (!std::isfinite(zmin) || !std::isfinite(zmax)) return;  // target == center: validate says so
  p.farPlane = std::max(zmax * 1.05, 1e-3);
  p.nearPlane = std::max(zmin * 0.9, p.farPlane * 1e-3);
}

double defaultBaseline(const RailParams& p) { return 0.1 * glm::length(p.target - p.center); }

RailParams defaultRailFor(const Bounds& bounds, int views, double aspect,
                          const std::optional<ViewHint>& hint) {
  RailParams p;
  p.views = views;
  p.aspect = aspect;
  p.fovDeg = 40.0;
  if (hint) {
    p.center = hint->eye;
    p.target = hint->target;
  } else {
    glm::dvec3 c{0}, size{2};
    if (!bounds.empty) {
      c = bounds.center();
      size = glm::max(bounds.size(), glm::dvec3(1e-6));
    }
    const double radius = 0.5 * glm::length(size);
    const double halfFov = glm::radians(p.fovDeg) * 0.5;
    const double halfFovMin = std::min(halfFov, std::atan(std::tan(halfFov) * aspect));
    p.target = c;
    p.center = c + glm::dvec3(0, 0, radius / std::sin(halfFovMin));
  }
  p.baseline = hint && hint->baseline > 0 ? hint->baseline : defaultBaseline(p);
  const double distance = glm::length(p.target - p.center);
  p.nearPlane = distance * 1e-3;
  p.farPlane = distance * 2.0;
  bracketDepthRange(p, bounds);
  return p;
}

CameraRail::CameraRail(const RailParams& params) : params_(params) {
  validateRail(params_);
  d_ = glm::normalize(params_.target - params_.center);
  r_ = glm::normalize(glm::cross(d_, glm::normalize(params_.up)));
  u_ = glm::cross(r_, d_);
}

double CameraRail::offset(int view) const {
  const int n = params_.views;
  if (n == 1) return 0.0;
  return (static_cast<double>(view) / (n - 1) - 0.5) * params_.baseline;
}

glm::dmat4 CameraRail::viewRelative() const {
  // Rows are r, u, -d: view space looks down -z with x along r.
  glm::dmat4 m(1.0);
  m[0][0] = r_.x; m[1][0] = r_.y; m[2][0] = r_.z;
  m[0][1] = u_.x; m[1][1] = u_.y; m[2][1] = u_.z;
  m[0][2] = -d_.x; m[1][2] = -d_.y; m[2][2] = -d_.z;
  return m;
}

glm::dmat4 CameraRail::view(int v) const {
  const glm::dvec3 eye = position(v);
  glm::dmat4 m = viewRelative();
  m[3] = glm::dvec4(-glm::dot(r_, eye), -glm::dot(u_, eye), glm::dot(d_, eye), 1.0);
  return m;
}

double CameraRail::p11() const { return 1.0 / std::tan(glm::radians(params_.fovDeg) * 0.5); }
double CameraRail::p00() const { return p11() / params_.aspect; }

double CameraRail::ndcShift(int v) const {
  return params_.focus ? p00() * offset(v) / *params_.focus : 0.0;
}

double CameraRail::refocusShift(int v, int width, double focus) const {
  if (!(std::isfinite(focus) && focus > 0))
    throw Error("refocus: the distance must be finite and > 0 (got " + std::to_string(focus) + ")",
                ErrorKind::BadInput);
  const double inv0 = params_.focus ? 1.0 / *params_.focus : 0.0;
  return 0.5 * width * p00() * offset(v) * (1.0 / focus - inv0);
}

glm::dmat4 CameraRail::projection(int v, bool reversedZ) const {
  const double n = params_.nearPlane, f = params_.farPlane;
  glm::dmat4 m(0.0);
  m[0][0] = p00();
  m[1][1] = p11();
  // clip.x += shift * w, and w = -z_view.
  m[2][0] = -ndcShift(v);
  m[2][3] = -1.0;
  if (reversedZ) {
    // depth = n (f / z ... ): maps z = -n to 1 and z = -f to 0 in a [0, 1] clip range.
    m[2][2] = n / (f - n);
    m[3][2] = f * n / (f - n);
  } else {
    m[2][2] = -(f + n) / (f - n);
    m[3][2] = -2.0 * f * n / (f - n);
  }
  return m;
}

glm::dvec3 CameraRail::projectToPixel(const glm::dvec3& world, int v, int width,
                                      int height) const {
  const glm::dvec4 viewPos = view(v) * glm::dvec4(world, 1.0);
  const glm::dvec4 clip = projection(v) * viewPos;
  const double ndcX = clip.x / clip.w, ndcY = clip.y / clip.w;
  const double px = (ndcX * 0.5 + 0.5) * width;
  const double py = (1.0 - (ndcY * 0.5 + 0.5)) * height;
  return {px, py, -viewPos.z};
}

}  // namespace epivol
