#include "SceneFraming.h"

#include <algorithm>
#include <cmath>

#include "RequestError.h"
#include "epivol/Error.h"

namespace epivol::server {
namespace {

glm::dvec3 toGlm(const protocol::Vec3& v) { return {v[0], v[1], v[2]}; }

}  // namespace

RailParams railFor(const protocol::RailSpec& spec, const Bounds& bounds, double aspect,
                   const std::optional<ViewHint>& hint) {
  // The same defaults as `epivol render` (clients/common/CliOptions.cpp), so one request
  // gives the same views offline and through the daemon.
  RailParams rail = defaultRailFor(bounds, spec.views, aspect, hint);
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
    bracketDepthRange(rail, bounds);
    rail.baseline = defaultBaseline(rail);
  }
  if (spec.baseline) rail.baseline = *spec.baseline;
  // The decoder checked that a view cone comes with a focus and without a baseline.
  if (spec.viewConeDeg && spec.focus) rail.baseline = baselineFromViewCone(*spec.focus, *spec.viewConeDeg);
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
