#pragma once
// Flags shared by `epivol render` and `epivol-client render`: the camera rail, the view size and
// the output. Parsing errors name the flag and the bad value.
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>

#include "epivol/CameraRail.h"
#include "epivol/Quilt.h"
#include "epivol/Scene.h"

namespace epivol::cli {

struct RailFlags {
  std::string camera, target, up;  // "X,Y,Z"
  std::optional<int> views;
  std::optional<double> baseline, fov, nearPlane, farPlane, focus, viewCone;
};

struct ViewFlags {
  std::string size = "420x560";  // per view
  std::string quiltGrid;         // "CxR"
};

void addRailFlags(CLI::App& app, RailFlags& flags);
void addViewFlags(CLI::App& app, ViewFlags& flags);

glm::dvec3 parseVec3(const std::string& flag, const std::string& text);
glm::ivec2 parseSize(const std::string& flag, const std::string& text);  // "WxH", both >= 1
QuiltGrid parseGrid(const std::string& flag, const std::string& text);   // "CxR"
bool parseOnOff(const std::string& flag, const std::string& text);

// Rail from the flags, with defaults that frame the scene (its view hint, else its bounds);
// throws epivol::Error naming the flag.
RailParams railFromFlags(const RailFlags& flags, const Bounds& bounds, double aspect,
                         const std::optional<ViewHint>& hint = std::nullopt);

// The rail of one frame of a camera path: the flags' rail with its centre and target moved to
// the pose's, near/far and default baseline bracketed again for that camera, and the pose's
// focus and baseline, when it has them, in place of --focus and --baseline/--view-cone.
RailParams railAtPose(const RailFlags& flags, const Bounds& bounds, double aspect,
                      const glm::dvec3& camera, const glm::dvec3& target,
                      std::optional<double> focus, std::optional<double> baseline);

}  // namespace epivol::cli
