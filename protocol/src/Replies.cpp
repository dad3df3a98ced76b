// Replies: fields a newer server adds are ignored, so clients keep working when the server grows;
// every field this version knows is checked as strictly as in a request.
#include <stdexcept>

#include "Wire.h"

namespace epivol::protocol {
namespace {

using namespace detail;

double asNonNegative(const Field& field) {
  const double value = asNumber(field);
  if (value < 0) badField(field, "a number >= 0");
  return value;
}

int asCount(const Field& field, std::int64_t min) {
  return static_cast<int>(asInteger(field, min, kIntMax));
}

SceneInfo readSceneInfo(ObjectReader& object) {
  SceneInfo out;
  out.name = asString(object.value("name"));
  out.triangles = asUnsigned(object.value("triangles"));
  out.gpuBytes = asUnsigned(object.value("gpu_bytes"));
  return out;
}

Json& writeSceneInfo(Json& object, const SceneInfo& scene) {
  object["name"] = scene.name;
  object["triangles"] = scene.triangles;
  object["gpu_bytes"] = scene.gpuBytes;
  return object;
}

// ---- Bodies, one reader and one writer per reply type --------------------------------------

template <class Empty>
  requires std::is_empty_v<Empty>
Empty read(ObjectReader&, std::type_identity<Empty>) {
  return {};
}

PongReply read(ObjectReader& header, std::type_identity<PongReply>) {
  PongReply out;
  out.version = asString(header.value("version"));
  out.glRenderer = asString(header.value("gl_renderer"));
  out.uptimeS = asNonNegative(header.value("uptime_s"));
  return out;
}

SceneLoadedReply read(ObjectReader& header, std::type_identity<SceneLoadedReply>) {
  return {readSceneInfo(header)};
}

ScenesReply read(ObjectReader& header, std::type_identity<ScenesReply>) {
  const Field scenes = header.value("scenes");
  if (!scenes.json.is_array()) badField(scenes, "an array");
  ScenesReply out;
  for (std::size_t i = 0; i < scenes.json.size(); ++i) {
    ObjectReader scene(Field{scenes.json[i], scenes.path + "[" + std::to_string(i) + "]"});
    out.scenes.push_back(readSceneInfo(scene));
  }
  return out;
}

AcceptedReply read(ObjectReader& header, std::type_identity<AcceptedReply>) {
  return {asCount(header.value("views"), 1)};
}

SliceReply read(ObjectReader& header, std::type_identity<SliceReply>) {
  SliceReply out;
  out.view = asCount(header.value("view"), 0);
  out.width = asCount(header.value("width"), 1);
  out.height = asCount(header.value("height"), 1);
  out.format = asEnum<ImageFormat>(header.value("format"), kImageFormatNames);
  return out;
}

QuiltReply read(ObjectReader& header, std::type_identity<QuiltReply>) {
  QuiltReply out;
  out.cols = asCount(header.value("cols"), 1);
  out.rows = asCount(header.value("rows"), 1);
  const Field aspect = header.value("aspect");
  out.aspect = asNumber(aspect);
  if (!(out.aspect > 0)) badField(aspect, "a number greater than 0");
  out.format = asEnum<ImageFormat>(header.value("format"), kImageFormatNames);
  out.suffix = asString(header.value("suffix"));
  return out;
}

NativeReply read(ObjectReader& header, std::type_identity<NativeReply>) {
  NativeReply out;
  out.width = asCount(header.value("width"), 1);
  out.height = asCount(header.value("height"), 1);
  out.format = asEnum<ImageFormat>(header.value("format"), kImageFormatNames);
  return out;
}

DoneReply read(ObjectReader& header, std::type_identity<DoneReply>) {
  DoneReply out;
  out.views = asCount(header.value("views"), 1);
  out.frameMs = asNonNegative(header.value("frame_ms"));
  const Field stages = header.value("stages_ms");
  if (!stages.json.is_object()) badField(stages, "an object");
  for (const auto& [name, ms] : stages.json.items()) {
    out.stagesMs.emplace_back(name,
                              asNonNegative(Field{ms, stages.path + "." + clipUtf8(name, 64)}));
  }
  return out;
}

StatsReply read(ObjectReader& header, std::type_identity<StatsReply>) {
  StatsReply out;
  out.queueDepth = asUnsigned(header.value("queue_depth"));
  out.active = asUnsigned(header.value("active"));
  out.scenes = asUnsigned(header.value("scenes"));
  out.served = asUnsigned(header.value("served"));
  out.errors = asUnsigned(header.value("errors"));
  out.uptimeS = asNonNegative(header.value("uptime_s"));
  return out;
}

ErrorReply read(ObjectReader& header, std::type_identity<ErrorReply>) {
  ErrorReply out;
  const Field code = header.value("code");
  const auto parsed = parseErrorCode(asString(code));
  if (!parsed) {
    std::string names;
    for (const ErrorEntry& entry : errorTable()) {
      names += (names.empty() ? "" : ", ") + std::string(entry.name);
    }
    fail(ErrorCode::BadRequest, code.path + " must be one of " + names + ", got \"" +
                                    clipUtf8(asString(code), 64) + "\"");
  }
  out.error.code = *parsed;
  // Cut like the encoder does, so a long message from another implementation still reads.
  out.error.message = clipUtf8(asString(header.value("message")), kMaxErrorMessageBytes);
  out.error.retryable = asBool(header.value("retryable"));
  if (const auto duplicate = header.find("duplicate_id")) {
    out.error.duplicateId = clipUtf8(asString(*duplicate), 256);
  }
  return out;
}

template <class Empty>
  requires std::is_empty_v<Empty>
void write(Json&, const Empty&) {}

void write(Json& header, const PongReply& reply) {
  header["version"] = reply.version;
  header["gl_renderer"] = reply.glRenderer;
  header["uptime_s"] = reply.uptimeS;
}

void write(Json& header, const SceneLoadedReply& reply) { writeSceneInfo(header, reply.scene); }

void write(Json& header, const ScenesReply& reply) {
  Json scenes = Json::array();
  for (const SceneInfo& scene : reply.scenes) {
    Json object = Json::object();
    scenes.push_back(writeSceneInfo(object, scene));
  }
  header["scenes"] = std::move(scenes);
}

void write(Json& header, const AcceptedReply& reply) { header["views"] = reply.views; }

void write(Json& header, const SliceReply& reply) {
  header["view"] = reply.view;
  header["width"] = reply.width;
  header["height"] = reply.height;
  header["format"] = wireName(reply.format);
}

void write(Json& header, const QuiltReply& reply) {
  header["cols"] = reply.cols;
  header["rows"] = reply.rows;
  header["aspect"] = reply.aspect;
  header["format"] = wireName(reply.format);
  header["suffix"] = reply.suffix;
}

void write(Json& header, const NativeReply& reply) {
  header["width"] = reply.width;
  header["height"] = reply.height;
  header["format"] = wireName(reply.format);
}

void write(Json& header, const DoneReply& reply) {
  header["views"] = reply.views;
  header["frame_ms"] = reply.frameMs;
  Json stages = Json::object();
  for (const auto& [name, ms] : reply.stagesMs) {
    if (stages.contains(name)) {
      throw std::invalid_argument("encodeReply: done repeats the stage \"" + name + "\"");
    }
    stages[name] = ms;
  }
  header["stages_ms"] = std::move(stages);
}

void write(Json& header, const StatsReply& reply) {
  header["queue_depth"] = reply.queueDepth;
  header["active"] = reply.active;
  header["scenes"] = reply.scenes;
  header["served"] = reply.served;
  header["errors"] = reply.errors;
  header["uptime_s"] = reply.uptimeS;
}

void write(Json& header, const ErrorReply& reply) {
  header["code"] = errorCodeName(reply.error.code);
  header["message"] = clipUtf8(reply.error.message, kMaxErrorMessageBytes);
  header["retryable"] = reply.error.retryable;
  if (reply.error.duplicateId) header["duplicate_id"] = *reply.error.duplicateId;
}

std::optional<std::string> payloadProblem(const Reply& reply, bool present, std::size_t bytes) {
  const bool takesPayload = std::holds_alternative<SliceReply>(reply) ||
                            std::holds_alternative<QuiltReply>(reply) ||
                            std::holds_alternative<NativeReply>(reply);
  if (auto problem = detail::payloadProblem(
          messageType(reply), takesPayload ? PayloadRule::Required : PayloadRule::None, present,
          bytes)) {
    return problem;
  }
  // Raw pixels have one valid size; a file format carries its own.
  const auto rawSizeProblem = [&](const char* what, int width, int height,
                                  ImageFormat format) -> std::optional<std::string> {
    if (format != ImageFormat::Rgba8) return std::nullopt;
    const std::uint64_t expected =
        saturatingMul(saturatingMul(static_cast<std::uint64_t>(width), height), 4);
    if (bytes == expected) return std::nullopt;
    return "rgba8 " + std::string(what) + " of " + std::to_string(width) + "x" +
           std::to_string(height) + " needs " + std::to_string(expected) +
           " payload bytes, got " + std::to_string(bytes);
  };
  if (const auto* slice = std::get_if<SliceReply>(&reply)) {
    return rawSizeProblem("slice", slice->width, slice->height, slice->format);
  }
  if (const auto* native = std::get_if<NativeReply>(&reply)) {
    return rawSizeProblem("native image", native->width, native->height, native->format);
  }
  return std::nullopt;
}

}  // namespace

DecodedReply decodeReply(const Frames& frames) {
  DecodedReply out;
  try {
    const Json header = readHeader(frames);
    ObjectReader reader(Field{header, ""});
    const Field id = reader.value("id");
    if (id.json.is_string()) {
      out.id = asString(id);
    } else if (!id.json.is_null()) {
      badField(id, "a string or null");
    }
    const std::string type = asString(reader.value("type"));
    auto reply = readByType<Reply>(type, [&](auto tag) { return read(reader, tag); });
    if (!reply) {
      fail(ErrorCode::BadRequest, "type \"" + clipUtf8(type, 64) + "\" is not a reply type");
    }
    if (!out.id && !std::holds_alternative<ErrorReply>(*reply)) {
      fail(ErrorCode::BadRequest, "id must be a string in a " + type + " reply");
    }
    const std::size_t bytes = payloadBytes(frames);
    if (auto problem = payloadProblem(*reply, frames.size() > 2, bytes)) {
      fail(ErrorCode::BadRequest, *problem);
    }
    // The client holds the frames already; only the per-frame rule of the protocol applies.
    checkPayloadSize(frames, std::numeric_limits<std::uint64_t>::max());
    out.payload = joinPayload(frames, bytes);
    out.message = std::move(reply);
  } catch (const DecodeFailure& failure) {
    out.error = failure.error;
  }
  return out;
}

Frames encodeReply(const std::optional<std::string>& id, const Reply& reply,
                   std::span<const std::uint8_t> payload, std::size_t maxFrameBytes) {
  if (!id && !std::holds_alternative<ErrorReply>(reply)) {
    throw std::invalid_argument("encodeReply: a " + std::string(messageType(reply)) +
                                " reply needs the request's id");
  }
  if (auto problem = payloadProblem(reply, !payload.empty(), payload.size())) {
    throw std::invalid_argument("encodeReply: " + *problem);
  }
  Json header = {{"type", messageType(reply)}, {"id", id ? Json(*id) : Json(nullptr)}};
  std::visit([&](const auto& body) { write(header, body); }, reply);
  return makeFrames(header, payload, maxFrameBytes);
}

Frames encodeError(const std::optional<std::string>& id, const ErrorInfo& error) {
  return encodeReply(id, ErrorReply{error});
}

}  // namespace epivol::protocol
