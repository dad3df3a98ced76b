// Requests: read strictly (unknown fields are errors, so a client's typo or a feature this server
// lacks is reported rather than silently ignored) and written by encodeRequest.
#include <algorithm>
#include <cctype>
#include <stdexcept>

#include "Wire.h"
#include "epivol/Error.h"

namespace epivol::protocol {
namespace {

using namespace detail;

constexpr std::string_view kGlbFormat = "glb";  // the one upload format
constexpr std::int64_t kMaxLayers = 64;          // the renderer's peeling limit
constexpr double kMaxFragmentBudgetMiB = 1 << 20;  // 1 TiB: far beyond any GPU, and exact in bytes

// The decoder only refuses paths that are obviously not below the scene root; the server still
// resolves the path (symlinks included) and checks that it stays inside the root.
std::string asScenePath(const Field& field) {
  std::string path = asName(field, kMaxPathChars);
  const bool absolute = path[0] == '/' || path[0] == '\\' ||
                        (path.size() >= 2 && std::isalpha(static_cast<unsigned char>(path[0])) &&
                         path[1] == ':');
  if (absolute) fail(ErrorCode::Forbidden, field.path + " must be relative to the scene root");
  std::size_t begin = 0;
  while (begin <= path.size()) {
    const std::size_t end = std::min(path.find_first_of("/\\", begin), path.size());
    if (path.compare(begin, end - begin, "..") == 0) {
      fail(ErrorCode::Forbidden, field.path + " must not contain \"..\"");
    }
    begin = end + 1;
  }
  return path;
}

double asPositive(const Field& field) {
  const double value = asNumber(field);
  if (!(value > 0)) badField(field, "a number greater than 0");
  return value;
}

RailSpec readRail(ObjectReader rail, const DevicePreset* device) {
  RailSpec out;
  const auto center = rail.find("center");
  const auto target = rail.find("target");
  if (center.has_value() != target.has_value()) {
    fail(ErrorCode::BadRequest, rail.path("center") + " and " + rail.path("target") +
                                    " go together: give both or neither");
  }
  if (center) {
    out.center = asVec3(*center);
    out.target = asVec3(*target);
  }
  if (const auto up = rail.find("up")) out.up = asVec3(*up);
  if (const auto baseline = rail.find("baseline")) {
    out.baseline = asNumber(*baseline);
    if (*out.baseline < 0) badField(*baseline, "a number >= 0");
  }
  if (const auto views = rail.find("views"); views || !device) {
    out.views = static_cast<int>(asInteger(views ? *views : rail.value("views"), 1, kIntMax));
  } else {
    out.views = device->views;
  }
  if (const auto fov = rail.find("fov_deg")) {
    out.fovDeg = asNumber(*fov);
    if (!(out.fovDeg > 0 && out.fovDeg < 180)) badField(*fov, "a number in (0, 180)");
  }
  if (const auto focus = rail.find("focus")) out.focus = asPositive(*focus);
  if (const auto nearPlane = rail.find("near")) out.nearPlane = asPositive(*nearPlane);
  if (const auto farPlane = rail.find("far")) {
    out.farPlane = asPositive(*farPlane);
    if (out.nearPlane && !(*out.farPlane > *out.nearPlane)) {
      badField(*farPlane, "greater than " + rail.path("near"));
    }
  }
  if (const auto cone = rail.find("view_cone")) {
    out.viewConeDeg = asNumber(*cone);
    if (!(*out.viewConeDeg > 0 && *out.viewConeDeg < 180)) badField(*cone, "a number in (0, 180)");
    if (!out.focus) fail(ErrorCode::BadRequest, cone->path + " needs " + rail.path("focus"));
    if (out.baseline) {
      fail(ErrorCode::BadRequest, cone->path + " and " + rail.path("baseline") +
                                      " both set the baseline: give one");
    }
  } else if (device && out.focus && !out.baseline) {
    out.viewConeDeg = device->viewConeDeg;
  }
  rail.rejectUnread();
  return out;
}

// The vendor's calibration object, checked by the renderer's own parser so that the messages are
// the CLI's (`calibration: field 'slope' is missing ...`), with the field's path in front.
Calibration asCalibration(const Field& field) {
  if (!field.json.is_object()) badField(field, "the panel's calibration object");
  try {
    return parseCalibration(field.json.dump());
  } catch (const Error& e) {
    std::string_view why = e.what();
    if (why.starts_with("calibration")) why.remove_prefix(std::string_view("calibration").size());
    fail(ErrorCode::BadRequest, clipUtf8(field.path + std::string(why), kMaxErrorMessageBytes));
  }
}

Json calibrationJson(const Calibration& c) {
  const auto value = [](auto v) { return Json{{"value", v}}; };
  Json out = {{"pitch", value(c.pitch)},        {"slope", value(c.slope)},
              {"center", value(c.center)},      {"DPI", value(c.dpi)},
              {"screenW", value(c.screenW)},    {"screenH", value(c.screenH)},
              {"flipImageX", value(c.flipImageX ? 1 : 0)},
              {"invView", value(c.invView ? 1 : 0)}};
  if (c.viewCone) out["viewCone"] = value(*c.viewCone);
  return out;
}

OutputSpec readOutput(ObjectReader output, int views, const DevicePreset* device) {
  OutputSpec out;
  out.kind = asEnum<OutputKind>(output.value("kind"), kOutputKindNames);
  out.format = asEnum<ImageFormat>(output.value("format"), kImageFormatNames);
  if (const auto calibration = output.find("calibration")) {
    if (out.kind != OutputKind::Native) {
      fail(ErrorCode::BadRequest, calibration->path + " is only for kind native");
    }
    out.calibration = asCalibration(*calibration);
  } else if (out.kind == OutputKind::Native) {
    fail(ErrorCode::BadRequest, output.path("calibration") +
                                    " is required with kind native (the panel's calibration, "
                                    "in the vendor's JSON format)");
  }
  if (const auto grid = output.find("grid")) {
    if (out.kind != OutputKind::Quilt) {
      fail(ErrorCode::BadRequest, grid->path + " is only for kind quilt");
    }
    const auto colsRows = asIntegers(*grid, 2, 1, kIntMax);
    if (colsRows[0] * colsRows[1] < views) {
      fail(ErrorCode::BadRequest, grid->path + " " + std::to_string(colsRows[0]) + "x" +
                                      std::to_string(colsRows[1]) + " holds fewer tiles than " +
                                      std::to_string(views) + " views");
    }
    out.grid = Grid{static_cast<int>(colsRows[0]), static_cast<int>(colsRows[1])};
  } else if (device && out.kind == OutputKind::Quilt && device->cols * device->rows >= views) {
    out.grid = Grid{device->cols, device->rows};
  }
  output.rejectUnread();
  return out;
}

// The server's limits, checked once the request is well formed so that BAD_REQUEST (fix your
// request) wins over TOO_LARGE (ask for less).
void checkLimits(const RenderRequest& request, const Limits& limits) {
  const std::uint64_t pixels = static_cast<std::uint64_t>(request.width) * request.height;
  if (pixels > limits.maxPixels) fail(tooLargeError("size", pixels, limits.maxPixels, "pixels"));
  const auto views = static_cast<std::uint64_t>(request.rail.views);
  if (views > limits.maxViews) fail(tooLargeError("rail.views", views, limits.maxViews, "views"));
  if (const std::uint64_t volume = saturatingMul(views, pixels); volume > limits.maxVolumePixels) {
    fail(tooLargeError("view volume", volume, limits.maxVolumePixels, "pixels"));
  }
  if (const auto& calibration = request.output.calibration) {
    const std::uint64_t panel =
        static_cast<std::uint64_t>(calibration->screenW) * static_cast<std::uint64_t>(calibration->screenH);
    if (panel > limits.maxVolumePixels) {
      fail(tooLargeError("native image", panel, limits.maxVolumePixels, "pixels"));
    }
  }
  if (const auto& grid = request.output.grid) {
    const std::uint64_t quilt =
        saturatingMul(static_cast<std::uint64_t>(grid->cols) * grid->rows, pixels);
    if (quilt > limits.maxVolumePixels) {
      fail(tooLargeError("quilt", quilt, limits.maxVolumePixels, "pixels"));
    }
  }
}

// ---- Bodies, one reader and one writer per request type ------------------------------------

template <class Empty>
  requires std::is_empty_v<Empty>
Empty read(ObjectReader&, std::type_identity<Empty>, const Limits&) {
  return {};
}

LoadSceneRequest read(ObjectReader& header, std::type_identity<LoadSceneRequest>, const Limits&) {
  LoadSceneRequest out;
  out.name = asName(header.value("name"), kMaxNameChars);
  const bool hasPath = header.has("path");
  const bool hasBuiltin = header.has("builtin");
  const bool hasFormat = header.has("format");
  if (hasPath + hasBuiltin + hasFormat != 1) {
    fail(ErrorCode::BadRequest, "load_scene takes exactly one of path, builtin, format");
  }
  if (header.has("detail") && !hasBuiltin) {
    fail(ErrorCode::BadRequest, "detail is only for builtin scenes");
  }
  if (hasPath) {
    out.source = LoadSceneRequest::FromPath{asScenePath(header.value("path"))};
  } else if (hasBuiltin) {
    LoadSceneRequest::Builtin builtin{asName(header.value("builtin"), kMaxNameChars)};
    if (const auto detail = header.find("detail")) {
      builtin.detail = static_cast<int>(asInteger(*detail, 0, kIntMax));
    }
    out.source = std::move(builtin);
  } else {
    const Field format = header.value("format");
    if (const std::string name = asString(format); name != kGlbFormat) {
      fail(ErrorCode::BadRequest, format.path + " must be \"" + std::string(kGlbFormat) +
                                      "\", got \"" + clipUtf8(name, 64) + "\"");
    }
    out.source = LoadSceneRequest::Glb{};
  }
  return out;
}

UnloadSceneRequest read(ObjectReader& header, std::type_identity<UnloadSceneRequest>,
                        const Limits&) {
  return {asName(header.value("name"), kMaxNameChars)};
}

const DevicePreset* readDevice(ObjectReader& header, RenderRequest& out) {
  const auto field = header.find("device");
  if (!field) return nullptr;
  std::string name = asName(*field, kMaxNameChars);
  const DevicePreset* device = findDevice(name);
  if (!device) {
    fail(ErrorCode::BadRequest, field->path + " must be one of " + std::string(deviceNameList()) +
                                    ", got \"" + clipUtf8(name, 64) + "\"");
  }
  out.device = std::move(name);
  return device;
}

bool readFlag(ObjectReader& header, std::string_view key, bool fallback) {
  const auto field = header.find(key);
  return field ? asBool(*field) : fallback;
}

// The renderer's options: each optional, with the CLI's default.
RenderSettings readSettings(ObjectReader& header, const OutputSpec& output) {
  RenderSettings out;
  out.ssao = readFlag(header, "ssao", out.ssao);
  out.specular = readFlag(header, "specular", out.specular);
  if (const auto depth = header.find("depth")) {
    out.depth = asBool(*depth);
    if (out.depth && output.format != ImageFormat::Exr) {
      fail(ErrorCode::BadRequest, "depth needs output.format exr (png and rgba8 carry no Z "
                                  "channel), got " + std::string(wireName(output.format)));
    }
    if (out.depth && output.kind == OutputKind::Native) {
      fail(ErrorCode::BadRequest, "depth is for slices and quilts; a native image has no Z "
                                  "channel (each sub-pixel shows another view)");
    }
  }
  if (const auto layers = header.find("max_layers")) {
    out.maxLayers = static_cast<int>(asInteger(*layers, 1, kMaxLayers));
  }
  out.depthOffset = readFlag(header, "depth_offset", out.depthOffset);
  out.layerReduction = readFlag(header, "layer_reduction", out.layerReduction);
  out.coalesce = readFlag(header, "coalesce", out.coalesce);
  out.visibility = readFlag(header, "visibility", out.visibility);
  if (const auto field = header.find("interpolator")) {
    out.interpolator = asEnum<Interpolator>(*field, kInterpolatorNames);
  }
  if (const auto field = header.find("acquisition")) {
    out.acquisition = asEnum<Acquisition>(*field, kAcquisitionNames);
  }
  if (const auto field = header.find("shading")) {
    out.shading = asEnum<Shading>(*field, kShadingNames);
  }
  if (const auto field = header.find("coverage")) {
    out.coverage = asEnum<Coverage>(*field, kCoverageNames);
  }
  if (const auto field = header.find("heuristic")) {
    out.heuristic = asEnum<Heuristic>(*field, kHeuristicNames);
  }
  if (const auto field = header.find("spec_mode")) {
    out.specMode = asEnum<SpecMode>(*field, kSpecModeNames);
    if (out.specMode == SpecMode::Piecewise && !out.specular) {
      fail(ErrorCode::BadRequest, field->path + " \"piecewise\" needs specular true (it says how the "
                                                "specular term is evaluated)");
    }
  }
  if (const auto field = header.find("spec_splits")) {
    out.specSplits = static_cast<int>(asInteger(*field, 1, kMaxSpecSplits));
  }
  if (const auto field = header.find("hole_threshold")) {
    out.holeThreshold = asNumber(*field);
    if (!(out.holeThreshold >= 0 && out.holeThreshold <= 100)) badField(*field, "a percentage in [0, 100]");
  }
  if (const auto field = header.find("max_source_views")) {
    out.maxSourceViews = static_cast<int>(asInteger(*field, 2, 64));
  }
  if (const auto budget = header.find("fragment_budget")) {
    out.fragmentBudgetMiB = asNumber(*budget);
    if (!(out.fragmentBudgetMiB >= 0 && out.fragmentBudgetMiB <= kMaxFragmentBudgetMiB)) {
      badField(*budget, "a number of MiB in [0, " +
                            std::to_string(static_cast<long long>(kMaxFragmentBudgetMiB)) + "]");
    }
  }
  return out;
}

RenderRequest read(ObjectReader& header, std::type_identity<RenderRequest>, const Limits& limits) {
  RenderRequest out;
  out.scene = asName(header.value("scene"), kMaxNameChars);
  const DevicePreset* device = readDevice(header, out);
  if (const auto size = header.find("size"); size || !device) {
    const auto wh = asIntegers(size ? *size : header.value("size"), 2, 1, kIntMax);
    out.width = static_cast<int>(wh[0]);
    out.height = static_cast<int>(wh[1]);
  } else {
    out.width = device->tileWidth;
    out.height = device->tileHeight;
  }
  out.pipeline = asEnum<Pipeline>(header.value("pipeline"), kPipelineNames);
  // With a device the rail may be left out: the preset's views along a rail framed by the server.
  static const Json kEmptyObject = Json::object();
  const auto rail = header.find("rail");
  out.rail = readRail(ObjectReader(rail || !device ? (rail ? *rail : header.value("rail"))
                                                   : Field{kEmptyObject, "rail"}),
                      device);
  out.output = readOutput(ObjectReader(header.value("output")), out.rail.views, device);
  out.settings = readSettings(header, out.output);
  if (const auto refocus = header.find("refocus")) out.refocus = asPositive(*refocus);
  checkLimits(out, limits);
  return out;
}

CancelRequest read(ObjectReader& header, std::type_identity<CancelRequest>, const Limits&) {
  return {asName(header.value("target"), kMaxIdChars)};
}

template <class Empty>
  requires std::is_empty_v<Empty>
void write(Json&, const Empty&) {}

void write(Json& header, const LoadSceneRequest& request) {
  header["name"] = request.name;
  if (const auto* path = std::get_if<LoadSceneRequest::FromPath>(&request.source)) {
    header["path"] = path->path;
  } else if (const auto* builtin = std::get_if<LoadSceneRequest::Builtin>(&request.source)) {
    header["builtin"] = builtin->builtin;
    if (builtin->detail) header["detail"] = *builtin->detail;
  } else {
    header["format"] = kGlbFormat;
  }
}

void write(Json& header, const UnloadSceneRequest& request) { header["name"] = request.name; }

void write(Json& header, const RenderRequest& request) {
  header["scene"] = request.scene;
  if (request.device) header["device"] = *request.device;
  header["size"] = Json::array({request.width, request.height});
  header["pipeline"] = wireName(request.pipeline);
  const RailSpec& rail = request.rail;
  Json railJson = Json::object();
  if (rail.center) railJson["center"] = toJson(*rail.center);
  if (rail.target) railJson["target"] = toJson(*rail.target);
  railJson["up"] = toJson(rail.up);
  if (rail.baseline) railJson["baseline"] = *rail.baseline;
  railJson["views"] = rail.views;
  railJson["fov_deg"] = rail.fovDeg;
  if (rail.focus) railJson["focus"] = *rail.focus;
  if (rail.nearPlane) railJson["near"] = *rail.nearPlane;
  if (rail.farPlane) railJson["far"] = *rail.farPlane;
  if (rail.viewConeDeg) railJson["view_cone"] = *rail.viewConeDeg;
  header["rail"] = std::move(railJson);
  Json output = Json::object();
  output["kind"] = wireName(request.output.kind);
  output["format"] = wireName(request.output.format);
  if (const auto& grid = request.output.grid) {
    output["grid"] = Json::array({grid->cols, grid->rows});
  }
  if (const auto& calibration = request.output.calibration) {
    output["calibration"] = calibrationJson(*calibration);
  }
  header["output"] = std::move(output);
  const RenderSettings& settings = request.settings;
  header["ssao"] = settings.ssao;
  header["specular"] = settings.specular;
  header["depth"] = settings.depth;
  header["max_layers"] = settings.maxLayers;
  header["depth_offset"] = settings.depthOffset;
  header["layer_reduction"] = settings.layerReduction;
  header["coalesce"] = settings.coalesce;
  header["interpolator"] = wireName(settings.interpolator);
  header["acquisition"] = wireName(settings.acquisition);
  header["shading"] = wireName(settings.shading);
  header["heuristic"] = wireName(settings.heuristic);
  header["hole_threshold"] = settings.holeThreshold;
  header["max_source_views"] = settings.maxSourceViews;
  header["fragment_budget"] = settings.fragmentBudgetMiB;
  header["visibility"] = settings.visibility;
  header["spec_mode"] = wireName(settings.specMode);
  header["spec_splits"] = settings.specSplits;
  header["coverage"] = wireName(settings.coverage);
  if (request.refocus) header["refocus"] = *request.refocus;
}

void write(Json& header, const CancelRequest& request) { header["target"] = request.target; }

std::optional<std::string> payloadProblem(const Request& request, bool present,
                                          std::size_t bytes) {
  const auto* load = std::get_if<LoadSceneRequest>(&request);
  if (load && std::holds_alternative<LoadSceneRequest::Glb>(load->source)) {
    return detail::payloadProblem("load_scene with format glb", PayloadRule::Required, present,
                                  bytes);
  }
  return detail::payloadProblem(messageType(request), PayloadRule::None, present, bytes);
}

}  // namespace

DecodedRequest decodeRequest(const Frames& frames, const Limits& limits) {
  DecodedRequest out;
  try {
    const Json header = readHeader(frames);
    ObjectReader reader(Field{header, ""});
    out.id = asName(reader.value("id"), kMaxIdChars);
    const std::string type = asString(reader.value("type"));
    auto request = readByType<Request>(type, [&](auto tag) { return read(reader, tag, limits); });
    if (!request) {
      fail(ErrorCode::BadRequest, "type \"" + clipUtf8(type, 64) + "\" is not a request type");
    }
    reader.rejectUnread();
    const std::size_t bytes = payloadBytes(frames);
    if (auto problem = payloadProblem(*request, frames.size() > 2, bytes)) {
      fail(ErrorCode::BadRequest, *problem);
    }
    checkPayloadSize(frames, limits.maxPayloadBytes);
    out.payload = joinPayload(frames, bytes);
    out.message = std::move(request);
  } catch (const DecodeFailure& failure) {
    out.error = failure.error;
  }
  return out;
}

Frames encodeRequest(const std::string& id, const Request& request,
                     std::span<const std::uint8_t> payload, std::size_t maxFrameBytes) {
  // A bad id would come back as an error with a null id that the client could not match.
  if (auto problem = nameProblem(id, kMaxIdChars)) {
    throw std::invalid_argument("encodeRequest: id " + *problem);
  }
  if (auto problem = payloadProblem(request, !payload.empty(), payload.size())) {
    throw std::invalid_argument("encodeRequest: " + *problem);
  }
  Json header = {{"type", messageType(request)}, {"id", id}};
  std::visit([&](const auto& body) { write(header, body); }, request);
  return makeFrames(header, payload, maxFrameBytes);
}

}  // namespace epivol::protocol
