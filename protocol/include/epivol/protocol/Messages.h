#pragma once
// Typed messages of protocol EPV1, one struct per header "type". The structs hold what the wire
// carries after validation; see protocol/README.md for the JSON of each one. kType is the wire
// name. Payload bytes travel beside the struct (see Codec.h), never inside it.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "epivol/Calibration.h"
#include "epivol/protocol/Errors.h"

namespace epivol::protocol {

using Vec3 = std::array<double, 3>;

// Wire enums. The renderer has its own Pipeline enum; this one is the stable wire vocabulary and
// the server maps one to the other, so renaming a renderer type never changes the protocol.
enum class Pipeline { Deferred, Multiview, Center, Dual, Hierarchical };
enum class OutputKind { Slices, Quilt, Native };
enum class ImageFormat { Png, Exr, Rgba8 };
enum class Interpolator { Compute, Geometry };
enum class Acquisition { Auto, Peel, SinglePass };
enum class Shading { Source, Resolve };
enum class Heuristic { Erosion, Reprojection };
enum class SpecMode { Fragment, Piecewise };
enum class Coverage { Auto, Point, Extent };

std::string_view wireName(Pipeline value);
std::string_view wireName(OutputKind value);
std::string_view wireName(ImageFormat value);
std::optional<Pipeline> parsePipeline(std::string_view name);
std::optional<OutputKind> parseOutputKind(std::string_view name);
std::optional<ImageFormat> parseImageFormat(std::string_view name);
std::string_view wireName(Interpolator value);
std::string_view wireName(Acquisition value);
std::optional<Interpolator> parseInterpolator(std::string_view name);
std::optional<Acquisition> parseAcquisition(std::string_view name);
std::string_view wireName(Shading value);
std::optional<Shading> parseShading(std::string_view name);
std::string_view wireName(Heuristic value);
std::optional<Heuristic> parseHeuristic(std::string_view name);
std::string_view wireName(SpecMode value);
std::optional<SpecMode> parseSpecMode(std::string_view name);
std::string_view wireName(Coverage value);
std::optional<Coverage> parseCoverage(std::string_view name);
// Piecewise specular's splits between the rail's ends: 1..kMaxSpecSplits (the renderer's
// kMaxSpecularSplits; server/RenderPlan.cpp checks that they agree).
inline constexpr int kMaxSpecSplits = 32;

// ---- Requests (client -> server) ------------------------------------------------------------

struct PingRequest {
  static constexpr std::string_view kType = "ping";
  bool operator==(const PingRequest&) const = default;
};

struct LoadSceneRequest {
  static constexpr std::string_view kType = "load_scene";
  struct FromPath {
    std::string path;  // relative to the server's scene root; never absolute, never ".."
    bool operator==(const FromPath&) const = default;
  };
  struct Builtin {
    std::string builtin;        // procedural scene name, e.g. "atrium"
    std::optional<int> detail;  // none = the generator's default detail
    bool operator==(const Builtin&) const = default;
  };
  struct Glb {  // the .glb bytes are the message payload
    bool operator==(const Glb&) const = default;
  };

  std::string name;  // the name later requests use
  std::variant<FromPath, Builtin, Glb> source;
  bool operator==(const LoadSceneRequest&) const = default;
};

struct UnloadSceneRequest {
  static constexpr std::string_view kType = "unload_scene";
  std::string name;
  bool operator==(const UnloadSceneRequest&) const = default;
};

struct ListScenesRequest {
  static constexpr std::string_view kType = "list_scenes";
  bool operator==(const ListScenesRequest&) const = default;
};

// The camera rail of DESIGN.md. An empty optional means "absent": the server fills it from the
// scene (renderer defaultRailFor and the scene bounds), so a client can render a scene it knows
// nothing about. Fields with a fixed default carry it here.
struct RailSpec {
  std::optional<Vec3> center;      // with target, or neither: both framed from the scene bounds
  std::optional<Vec3> target;
  Vec3 up{0, 1, 0};
  std::optional<double> baseline;  // >= 0; none = a fraction of the center-target distance
  int views = 0;                   // 1..2^31-1, and at most Limits::maxViews
  double fovDeg = 40;              // vertical, in (0, 180)
  std::optional<double> focus;     // zero-parallax distance > 0; none = parallel cameras
  std::optional<double> nearPlane; // > 0; none = derived from the scene bounds
  std::optional<double> farPlane;  // > near when both are given; none = derived
  // View cone in degrees, (0, 180): baseline = 2 focus tan(cone / 2). Needs focus, excludes
  // baseline; with a device and a focus but neither, the device's cone.
  std::optional<double> viewConeDeg;
  bool operator==(const RailSpec&) const = default;
};

struct Grid {
  int cols = 0;
  int rows = 0;
  bool operator==(const Grid&) const = default;
};

struct OutputSpec {
  OutputKind kind = OutputKind::Slices;
  ImageFormat format = ImageFormat::Png;
  std::optional<Grid> grid;  // quilt only; none = the server's default grid for the view count
  // Native only, and required there: the panel's calibration, sent as the vendor's JSON object
  // and checked by epivol::parseCalibration (so a bad one reads as it does on the CLI). The
  // native image is screenW x screenH.
  std::optional<Calibration> calibration;
  bool operator==(const OutputSpec&) const = default;
};

// The renderer's options, each named on the wire as `epivol render`'s flag in snake_case, with
// the CLI's defaults. Fields that only some pipelines use are accepted by all (as the CLI does).
struct RenderSettings {
  bool ssao = false;
  bool specular = false;
  bool depth = false;             // a Z channel in EXR output; exr only
  int maxLayers = 10;             // 1..64
  bool depthOffset = true;
  bool layerReduction = true;
  bool coalesce = true;
  Interpolator interpolator = Interpolator::Compute;
  Acquisition acquisition = Acquisition::Auto;
  Shading shading = Shading::Source;
  Heuristic heuristic = Heuristic::Reprojection;  // hierarchical
  double holeThreshold = 0.5;                    // hierarchical, percent of a view
  int maxSourceViews = 6;                        // hierarchical, 2..64
  double fragmentBudgetMiB = 256;  // >= 0
  bool visibility = false;
  // With specular: per fragment, or piecewise along the rail with spec_splits splits (1..32).
  // spec_mode piecewise without specular is refused.
  SpecMode specMode = SpecMode::Fragment;
  int specSplits = 4;
  // Epipolar: sub-pixel thin geometry sampled at pixel centres, or with each sample's extent
  // (compute interpolator); auto: extent where it applies (always under resolve shading and
  // for the hierarchical pipeline).
  Coverage coverage = Coverage::Auto;
  bool operator==(const RenderSettings&) const = default;
};

struct RenderRequest {
  static constexpr std::string_view kType = "render";
  std::string scene;
  // A display preset (Devices.h). The decoder fills what the request leaves out from it: size,
  // rail.views, output.grid (when it holds the views) and rail.view_cone (when there is a focus
  // and no baseline); the display's aspect is the views' projection aspect.
  std::optional<std::string> device;
  int width = 0;  // per view
  int height = 0;
  Pipeline pipeline = Pipeline::Deferred;
  RailSpec rail;
  OutputSpec output;
  RenderSettings settings;
  // Refocus after render (`epivol render --refocus`): the zero-parallax plane at this distance
  // (> 0), applied as the volume is read; quilt, slices and native alike. None: as rendered.
  std::optional<double> refocus;
  bool operator==(const RenderRequest&) const = default;
};

// The views' projection aspect (width / height): the device's when there is one, else the size's.
double viewAspect(const RenderRequest& request);

struct CancelRequest {
  static constexpr std::string_view kType = "cancel";
  std::string target;  // id of an earlier request from the same client
  bool operator==(const CancelRequest&) const = default;
};

struct StatsRequest {
  static constexpr std::string_view kType = "stats";
  bool operator==(const StatsRequest&) const = default;
};

using Request = std::variant<PingRequest, LoadSceneRequest, UnloadSceneRequest, ListScenesRequest,
                             RenderRequest, CancelRequest, StatsRequest>;

// ---- Replies (server -> client) -------------------------------------------------------------

struct PongReply {
  static constexpr std::string_view kType = "pong";
  std::string version;     // server version, e.g. "0.1.0"
  std::string glRenderer;  // GL_RENDERER of the server's context
  double uptimeS = 0;
  bool operator==(const PongReply&) const = default;
};

struct SceneInfo {
  std::string name;
  std::uint64_t triangles = 0;
  std::uint64_t gpuBytes = 0;
  bool operator==(const SceneInfo&) const = default;
};

struct SceneLoadedReply {
  static constexpr std::string_view kType = "scene_loaded";
  SceneInfo scene;  // its fields sit at the header's top level on the wire
  bool operator==(const SceneLoadedReply&) const = default;
};

struct SceneUnloadedReply {
  static constexpr std::string_view kType = "scene_unloaded";
  bool operator==(const SceneUnloadedReply&) const = default;
};

struct ScenesReply {
  static constexpr std::string_view kType = "scenes";
  std::vector<SceneInfo> scenes;
  bool operator==(const ScenesReply&) const = default;
};

struct AcceptedReply {
  static constexpr std::string_view kType = "accepted";
  int views = 0;
  bool operator==(const AcceptedReply&) const = default;
};

// Payload: the PNG or EXR file, or for rgba8 exactly width * height * 4 bytes, rows top-down.
struct SliceReply {
  static constexpr std::string_view kType = "slice";
  int view = 0;  // 0 = leftmost camera
  int width = 0;
  int height = 0;
  ImageFormat format = ImageFormat::Png;
  bool operator==(const SliceReply&) const = default;
};

// Payload: the quilt image (cols * width by rows * height pixels of the request), view 0 in the
// bottom-left tile, stored top-down.
struct QuiltReply {
  static constexpr std::string_view kType = "quilt";
  int cols = 0;
  int rows = 0;
  double aspect = 0;   // the display's view aspect (view width / height)
  ImageFormat format = ImageFormat::Png;
  std::string suffix;  // "_qs{cols}x{rows}a{aspect}", e.g. "_qs8x6a0.75"
  bool operator==(const QuiltReply&) const = default;
};

// Payload: a lenticular panel's native image (the calibration's screenW x screenH), stored
// top-down; for rgba8 exactly width * height * 4 bytes.
struct NativeReply {
  static constexpr std::string_view kType = "native";
  int width = 0;
  int height = 0;
  ImageFormat format = ImageFormat::Png;
  bool operator==(const NativeReply&) const = default;
};

struct DoneReply {
  static constexpr std::string_view kType = "done";
  int views = 0;
  double frameMs = 0;
  std::vector<std::pair<std::string, double>> stagesMs;  // in pipeline order; names unique
  bool operator==(const DoneReply&) const = default;
};

struct CancelledReply {
  static constexpr std::string_view kType = "cancelled";
  bool operator==(const CancelledReply&) const = default;
};

struct StatsReply {
  static constexpr std::string_view kType = "stats";
  std::uint64_t queueDepth = 0;  // requests waiting
  std::uint64_t active = 0;      // requests being rendered
  std::uint64_t scenes = 0;      // scenes resident
  std::uint64_t served = 0;      // final replies sent since start
  std::uint64_t errors = 0;      // of which errors
  double uptimeS = 0;
  bool operator==(const StatsReply&) const = default;
};

struct ErrorReply {
  static constexpr std::string_view kType = "error";
  ErrorInfo error;
  bool operator==(const ErrorReply&) const = default;
};

using Reply = std::variant<PongReply, SceneLoadedReply, SceneUnloadedReply, ScenesReply,
                           AcceptedReply, SliceReply, QuiltReply, NativeReply, DoneReply,
                           CancelledReply, StatsReply, ErrorReply>;

std::string_view messageType(const Request& request);
std::string_view messageType(const Reply& reply);

// Whether the reply ends its request: false only for accepted, slice, quilt and native, which a render
// sends before its done (or error).
bool isFinal(const Reply& reply);

}  // namespace epivol::protocol
