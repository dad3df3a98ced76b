#pragma once
// Flags shared by `epivol render` and `epivol-client render`: the camera rail, the view size and
// the output. Parsing errors name the flag and the bad value.
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>

#include "epivol/Calibration.h"
#include "epivol/CameraRail.h"
#include "epivol/Quilt.h"
#include "epivol/Renderer.h"
#include "epivol/Scene.h"
#include "epivol/protocol/Devices.h"
#include "epivol/protocol/Messages.h"

namespace epivol::cli {

struct RailFlags {
  std::string camera, target, up;  // "X,Y,Z"
  std::optional<int> views;
  std::optional<double> baseline, fov, nearPlane, farPlane, focus, viewCone;
};

struct ViewFlags {
  std::string size;       // per view, "WxH"; empty: the device's tile, else kDefaultSize
  std::string quiltGrid;  // "CxR"
};
inline constexpr const char* kDefaultSize = "420x560";  // Looking Glass Portrait's tile

// The renderer's options, as `epivol render` and `epivol-client render` both take them; on the
// wire each is the render field of the same name in snake_case (protocol/README.md).
struct RenderFlags {
  std::string ssao = "off", specular = "off", depthOffset = "on", layerReduction = "on",
              coalesce = "on";
  bool depth = false;
  int maxLayers = 10;
  std::string interpolator = "compute";
  std::string acquisition = "auto";
  std::string shading = "source";
  std::string coverage = "auto";
  std::string heuristic = "reprojection";
  double holeThreshold = 0.5;
  int maxSourceViews = 6;
  std::string visibility = "off";
  std::string specMode = "fragment";
  std::optional<int> specSplits;  // only with --spec-mode piecewise (default 4)
  double fragmentBudgetMiB = 256;
  std::string device;  // a preset of protocol/Devices.h; empty: none
  // Read options: refocus after render, and the lenticular panel's native image (wire:
  // `refocus`, `output.kind = "native"` with `output.calibration`).
  std::optional<double> refocus;
  std::string calibration, native;  // CAL.json, and the native image's .png or .exr
};

void addRailFlags(CLI::App& app, RailFlags& flags);
void addViewFlags(CLI::App& app, ViewFlags& flags);
void addRenderFlags(CLI::App& app, RenderFlags& flags);

// The renderer's options from the flags ; throws
// epivol::Error naming the flag. Sets every field of RenderOptions that RenderFlags holds.
void applyRenderFlags(const RenderFlags& flags, RenderOptions& options);
// The same flags as the wire's render settings.
protocol::RenderSettings renderSettings(const RenderFlags& flags);
// --refocus, checked (finite, > 0; throws epivol::Error naming the flag).
std::optional<double> refocusFromFlags(const RenderFlags& flags);
// --calibration and --native go together (throws naming the missing one); --native must end in
// .png or .exr; the calibration file is read and checked (loadCalibration's messages). Nothing
// when neither is given.
std::optional<Calibration> calibrationFromFlags(const RenderFlags& flags);

// The preset --device names (throws epivol::Error listing the presets when unknown), or nullptr
// when --device is not given.
const protocol::DevicePreset* deviceFromFlags(const RenderFlags& flags);
// Fills what the flags leave out from the preset: --size (its tile), --views, --quilt-grid (when
// it holds the views) and, with --focus but no --baseline or --view-cone, --view-cone.
void applyDevice(const protocol::DevicePreset& device, RailFlags& rail, ViewFlags& view);
// The view size: --size, else kDefaultSize.
glm::ivec2 viewSize(const ViewFlags& view);
// The table --list-devices prints.
std::string deviceTable();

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
