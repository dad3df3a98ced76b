#include "SceneFraming.h"

#include <algorithm>
#include <cmath>

#include "RequestError.h"
#include "epivol/Error.h"

namespace epivol::server {
namespace {

glm::dvec3 toGlm(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }

// Near and far that bracket the bounds along the view direction d (the same for every camera of
// the rail). The same rule as the offline CLI's rail flags (clients/common/CliOptions.cpp), so
// both frame a scene alike; it belongs in CameraRail.h next to defaultRailFor.
void bracketBounds(RailParams& rail, const Bounds& bounds) {
  const glm::dvec3 d = glm::normalize(rail.target - rail.center);
  double zmin = INFINITY, zmax = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const glm::dvec3 c((corner & 1) ? bounds.max.x : bounds.min.x,
                       (corner & 2) ? bounds.max.y : bounds.min.y,
                       (corner & 4) ? bounds.max.z : bounds.min.z);
    const double z = glm::dot(c - rail.center, d);
    zmin = std::min(zmin, z);
    zmax = std::max(zmax, z);
  }
  rail.farPlane = std::max(zmax * 1.05, 1e-3);
  rail.nearPlane = std::max(zmin * 0.9, rail.farPlane * 1e-3);
}

}  // namespace

RailParams railFor(const protocol::RailSpec& spec, const Bounds& bounds, double aspect) {
  RailParams rail = defaultRailFor(bounds, spec.views, aspect);
  rail.up = toGlm(spec.up);
  rail.fovDeg = spec.fovDeg;
  rail.focus = spec.focus;
  if (spec.center) {
    rail.center = toGlm(*spec.center);
    rail.target = toGlm(*spec.target);  // the decoder guarantees both or neither
    if (glm::length(rail.target - rail.center) == 0) {
      throw RequestError(protocol::ErrorCode::BadRequest,
                         "rail.target must differ from rail.center");
    }
    if (!bounds.empty) bracketBounds(rail, bounds);
    // Same fraction of the viewing distance as defaultRailFor uses.
    rail.baseline = 0.1 * glm::length(rail.target - rail.center);
  }
  if (spec.baseline) rail.baseline = *spec.baseline;
  if (spec.nearPlane) rail.nearPlane = *spec.nearPlane;
  if (spec.farPlane) rail.farPlane = *spec.farPlane;
  // Only one of near and far given: the derived one moves so that far stays beyond near.
  if (spec.nearPlane && !spec.farPlane && rail.farPlane <= rail.nearPlane) {
    rail.farPlane = rail.nearPlane * 2;
  }
  if (spec.farPlane && !spec.nearPlane && rail.nearPlane >= rail.farPlane) {
    rail.nearPlane = rail.farPlane * 1e-3;
  }
  try {
    validateRail(rail);
  } catch (const Error& e) {
    throw RequestError(protocol::ErrorCode::BadRequest, std::string("rail: ") + e.what());
  }
  return rail;
}

}  // namespace epivol::server
