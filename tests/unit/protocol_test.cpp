// The EPV1 wire protocol on its own: round trips of every message, every way a request can be
// malformed, payload framing, and the error table.
#include <algorithm>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "epivol/Error.h"
#include "epivol/protocol/Codec.h"

namespace epivol::protocol {
namespace {

using Json = nlohmann::ordered_json;

Frame bytes(std::string_view text) { return Frame(text.begin(), text.end()); }

// `raw` takes the header text as is (for malformed JSON); `message` serialises a Json header.
Frames raw(std::string_view header, std::vector<Frame> payload = {}) {
  Frames frames{bytes(kMagic), bytes(header)};
  for (Frame& frame : payload) frames.push_back(std::move(frame));
  return frames;
}

Frames message(const Json& header, std::vector<Frame> payload = {}) {
  return raw(header.dump(), std::move(payload));
}

Json headerOf(const Frames& frames) {
  return Json::parse(std::string(frames.at(1).begin(), frames.at(1).end()));
}

// A render request using every field, so that removing or breaking any one of them is a test.
Json fullRender() {
  return Json::parse(R"({
    "type": "render", "id": "r1", "scene": "atrium", "size": [420, 560], "pipeline": "center",
    "rail": {"center": [0, 1.5, 5], "target": [0, 1.5, 0], "up": [0, 1, 0], "baseline": 0.8,
             "views": 48, "fov_deg": 40, "focus": 5, "near": 0.1, "far": 100},
    "output": {"kind": "quilt", "format": "png", "grid": [8, 6]}})");
}

void expectError(const DecodedRequest& decoded, ErrorCode code, std::string_view messagePart,
                 const std::optional<std::string>& id) {
  ASSERT_FALSE(decoded.ok()) << "decoded although " << messagePart << " was expected";
  EXPECT_EQ(errorCodeName(decoded.error.code), errorCodeName(code)) << decoded.error.message;
  EXPECT_NE(decoded.error.message.find(messagePart), std::string::npos)
      << "message: " << decoded.error.message << "\nexpected to contain: " << messagePart;
  EXPECT_EQ(decoded.error.retryable, errorEntry(code).retryable);
  EXPECT_EQ(decoded.id, id);
}

void expectBadField(const Json& header, std::string_view messagePart) {
  SCOPED_TRACE(header.dump());
  expectError(decodeRequest(message(header)), ErrorCode::BadRequest, messagePart, "r1");
}

// "/rail/center/0" -> "rail.center[0]", the way error messages name fields.
std::string dottedPath(const std::string& pointer) {
  std::string out;
  std::size_t begin = 1;
  while (begin <= pointer.size()) {
    const std::size_t end = std::min(pointer.find('/', begin), pointer.size());
    const std::string token = pointer.substr(begin, end - begin);
    const bool index = !token.empty() && token.find_first_not_of("0123456789") == std::string::npos;
    out += index ? "[" + token + "]" : (out.empty() ? "" : ".") + token;
    begin = end + 1;
  }
  return out;
}

// ---- Error table --------------------------------------------------------------------------

TEST(ProtocolErrorTable, EveryCodeHasAUniqueNameThatParsesBack) {
  const std::vector<ErrorCode> all = {
      ErrorCode::BadRequest, ErrorCode::UnsupportedVersion, ErrorCode::NotFound,
      ErrorCode::Forbidden,  ErrorCode::TooLarge,           ErrorCode::Busy,
      ErrorCode::Cancelled,  ErrorCode::ShuttingDown,       ErrorCode::Internal,
      ErrorCode::DuplicateId};
  ASSERT_EQ(errorTable().size(), all.size());
  std::set<std::string_view> names;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const ErrorEntry& entry = errorEntry(all[i]);
    EXPECT_EQ(entry.code, all[i]);
    EXPECT_EQ(errorTable()[i].code, all[i]) << "table out of enum order at " << i;
    EXPECT_TRUE(names.insert(entry.name).second) << entry.name;
    EXPECT_FALSE(entry.description.empty()) << entry.name;
    EXPECT_EQ(parseErrorCode(entry.name), all[i]);
  }
  EXPECT_FALSE(parseErrorCode("bad_request"));
  EXPECT_FALSE(parseErrorCode(""));
}

TEST(ProtocolErrorTable, SpecNamesAndRetryAdvice) {
  EXPECT_EQ(errorCodeName(ErrorCode::BadRequest), "BAD_REQUEST");
  EXPECT_EQ(errorCodeName(ErrorCode::UnsupportedVersion), "UNSUPPORTED_VERSION");
  EXPECT_EQ(errorCodeName(ErrorCode::ShuttingDown), "SHUTTING_DOWN");
  EXPECT_TRUE(errorEntry(ErrorCode::Busy).retryable);
  EXPECT_TRUE(errorEntry(ErrorCode::ShuttingDown).retryable);
  EXPECT_FALSE(errorEntry(ErrorCode::BadRequest).retryable);
  EXPECT_FALSE(makeError(ErrorCode::TooLarge, "x").retryable);
  EXPECT_TRUE(makeError(ErrorCode::Busy, "x").retryable);
}

TEST(ProtocolErrorTable, TooLargeSaysNeededAndLimit) {
  const ErrorInfo error = tooLargeError("rail.views", 4096, 2048, "views");
  EXPECT_EQ(error.code, ErrorCode::TooLarge);
  EXPECT_EQ(error.message, "rail.views too large: needed 4096 views, limit 2048 views");
}

// ---- Round trips --------------------------------------------------------------------------

std::vector<Request> sampleRequests() {
  RenderRequest full;
  full.scene = "atrium";
  full.width = 420;
  full.height = 560;
  full.pipeline = Pipeline::Dual;
  full.rail = {Vec3{0, 1.5, 1e5}, Vec3{0.1, -2.25, 0}, Vec3{0, 0, 1}, 0.125, 2048, 27.5,
               5.0,               1e-3,                1e3};
  full.output = {OutputKind::Quilt, ImageFormat::Exr, Grid{64, 32}};
  full.settings = {true, true, true, 64, false, false, false, Interpolator::Geometry,
                   Acquisition::SinglePass, Shading::Resolve, Heuristic::Erosion, 2.5, 12, 0.5, true};
  RenderRequest device;  // a preset with a view cone, and every option at its default
  device.scene = "lkg";
  device.device = "go";
  device.width = 372;
  device.height = 682;
  device.pipeline = Pipeline::Center;
  device.rail.views = 66;
  device.rail.focus = 3.0;
  device.rail.viewConeDeg = 35.0;
  device.output = {OutputKind::Quilt, ImageFormat::Png, Grid{11, 6}};
  RenderRequest minimal;
  minimal.scene = "s";
  minimal.width = 1;
  minimal.height = 1;
  minimal.rail.views = 1;
  minimal.output = {OutputKind::Slices, ImageFormat::Rgba8, std::nullopt};
  RenderRequest native;  // a lenticular panel's native image, refocused
  native.scene = "atrium";
  native.width = 420;
  native.height = 560;
  native.pipeline = Pipeline::Dual;
  native.rail.views = 48;
  native.output.kind = OutputKind::Native;
  native.output.format = ImageFormat::Exr;
  native.output.calibration = Calibration{47.6, -5.5, 0.125, 324.0, 1536, 2048, true, false, 40.0};
  native.refocus = 12.5;
  RenderRequest noCone = native;  // viewCone is optional in the vendor's file
  noCone.output.calibration->viewCone.reset();
  noCone.output.format = ImageFormat::Rgba8;
  noCone.refocus.reset();
  return {PingRequest{},
          LoadSceneRequest{"atrium", LoadSceneRequest::FromPath{"sponza/Sponza.glb"}},
          LoadSceneRequest{"big", LoadSceneRequest::Builtin{"atrium", 4}},
          LoadSceneRequest{"cube", LoadSceneRequest::Builtin{"cube", std::nullopt}},
          UnloadSceneRequest{"atrium"},
          ListScenesRequest{},
          full,
          device,
          minimal,
          native,
          noCone,
          CancelRequest{"r1"},
          StatsRequest{}};
}

TEST(ProtocolRoundTrip, EveryRequestType) {
  std::set<std::string_view> types;
  for (const Request& request : sampleRequests()) {
    SCOPED_TRACE(std::string(messageType(request)));
    types.insert(messageType(request));
    const Frames frames = encodeRequest("req-7", request);
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(frames[0], bytes("EPV1"));
    const Json header = headerOf(frames);
    EXPECT_EQ(header.begin().key(), "type");
    EXPECT_EQ(header["type"], messageType(request));
    EXPECT_EQ(header["id"], "req-7");
    const DecodedRequest decoded = decodeRequest(frames);
    ASSERT_TRUE(decoded.ok()) << decoded.error.message;
    EXPECT_EQ(decoded.id, "req-7");
    EXPECT_EQ(*decoded.message, request);
    EXPECT_TRUE(decoded.payload.empty());
  }
  EXPECT_EQ(types.size(), std::variant_size_v<Request>) << "a request type has no sample";
}

TEST(ProtocolRoundTrip, GlbPayloadIsSplitAndReassembled) {
  const Request request = LoadSceneRequest{"upload", LoadSceneRequest::Glb{}};
  const Payload glb = bytes("glTF\x02\0\0\0 binary chunk bytes");
  const Frames frames = encodeRequest("u1", request, glb, 4);
  EXPECT_EQ(headerOf(frames)["format"], "glb");
  ASSERT_EQ(frames.size(), 2 + (glb.size() + 3) / 4);
  for (std::size_t i = 2; i < frames.size(); ++i) EXPECT_LE(frames[i].size(), 4u);
  const DecodedRequest decoded = decodeRequest(frames);
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  EXPECT_EQ(*decoded.message, request);
  EXPECT_EQ(decoded.payload, glb);
}

struct ReplySample {
  Reply reply;
  Payload payload;
};

std::vector<ReplySample> sampleReplies() {
  Payload rgba(3 * 2 * 4);
  for (std::size_t i = 0; i < rgba.size(); ++i) rgba[i] = static_cast<std::uint8_t>(i * 37);
  const std::uint64_t big = 1ull << 63;
  return {
      {PongReply{"0.1.0", "llvmpipe (LLVM 15.0.6, 256 bits)", 12.5}, {}},
      {SceneLoadedReply{{"atrium", 123456, big}}, {}},
      {SceneUnloadedReply{}, {}},
      {ScenesReply{}, {}},
      {ScenesReply{{{"atrium", 1, 2}, {"cube", 12, 4096}}}, {}},
      {AcceptedReply{48}, {}},
      {SliceReply{2, 3, 2, ImageFormat::Rgba8}, rgba},
      {SliceReply{0, 420, 560, ImageFormat::Png}, bytes("\x89PNG....")},
      {QuiltReply{8, 6, 0.75, ImageFormat::Exr, "_qs8x6a0.75"}, bytes("\x76\x2f\x31\x01")},
      {NativeReply{3, 2, ImageFormat::Rgba8}, rgba},
      {NativeReply{1536, 2048, ImageFormat::Png}, bytes("\x89PNG....")},
      {DoneReply{48, 33.25, {{"acquire", 4.5}, {"interpolate", 20}, {"slice", 0.25}}}, {}},
      {DoneReply{1, 0, {}}, {}},
      {CancelledReply{}, {}},
      {StatsReply{3, 1, 2, 1000, 7, 3600.5}, {}},
      {ErrorReply{makeError(ErrorCode::Busy, "queue full: 16 requests waiting")}, {}},
  };
}

TEST(ProtocolRoundTrip, EveryReplyType) {
  std::set<std::string_view> types;
  for (const ReplySample& sample : sampleReplies()) {
    SCOPED_TRACE(std::string(messageType(sample.reply)));
    types.insert(messageType(sample.reply));
    const Frames frames = encodeReply("req-7", sample.reply, sample.payload);
    EXPECT_EQ(frames.size(), sample.payload.empty() ? 2u : 3u);
    EXPECT_EQ(headerOf(frames)["type"], messageType(sample.reply));
    const DecodedReply decoded = decodeReply(frames);
    ASSERT_TRUE(decoded.ok()) << decoded.error.message;
    EXPECT_EQ(decoded.id, "req-7");
    EXPECT_EQ(*decoded.message, sample.reply);
    EXPECT_EQ(decoded.payload, sample.payload);
  }
  EXPECT_EQ(types.size(), std::variant_size_v<Reply>) << "a reply type has no sample";
}

TEST(ProtocolRoundTrip, ErrorWithNullIdForUnparsedHeader) {
  const DecodedRequest bad = decodeRequest(raw("{not json"));
  ASSERT_FALSE(bad.ok());
  const Frames frames = encodeError(bad.id, bad.error);
  EXPECT_TRUE(headerOf(frames)["id"].is_null());
  const DecodedReply decoded = decodeReply(frames);
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  EXPECT_FALSE(decoded.id);
  EXPECT_EQ(*decoded.message, Reply(ErrorReply{bad.error}));
}

// DUPLICATE_ID travels without an id and names the offending one in duplicate_id.
TEST(ProtocolRoundTrip, DuplicateIdErrorHasNoIdAndNamesTheId) {
  ErrorInfo error = makeError(ErrorCode::DuplicateId, "id \"7\" is in use");
  error.duplicateId = "7";
  const Frames frames = encodeError(std::nullopt, error);
  EXPECT_TRUE(headerOf(frames)["id"].is_null());
  EXPECT_EQ(headerOf(frames)["code"], "DUPLICATE_ID");
  EXPECT_EQ(headerOf(frames)["duplicate_id"], "7");
  const DecodedReply decoded = decodeReply(frames);
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  EXPECT_FALSE(decoded.id);
  EXPECT_EQ(*decoded.message, Reply(ErrorReply{error}));
  // Other errors carry no such field.
  EXPECT_FALSE(headerOf(encodeError("1", makeError(ErrorCode::Busy, "x"))).contains("duplicate_id"));
}

TEST(ProtocolRoundTrip, WireNamesOfEnums) {
  for (auto p : {Pipeline::Deferred, Pipeline::Multiview, Pipeline::Center, Pipeline::Dual,
                 Pipeline::Hierarchical}) {
    EXPECT_EQ(parsePipeline(wireName(p)), p);
  }
  EXPECT_EQ(wireName(Pipeline::Multiview), "multiview");
  EXPECT_EQ(wireName(OutputKind::Quilt), "quilt");
  EXPECT_EQ(wireName(ImageFormat::Rgba8), "rgba8");
  EXPECT_EQ(parseImageFormat("exr"), ImageFormat::Exr);
  EXPECT_EQ(parseOutputKind("slices"), OutputKind::Slices);
  EXPECT_FALSE(parsePipeline("holographic"));
}

TEST(ProtocolRoundTrip, OnlyRenderProgressRepliesAreNotFinal) {
  for (const ReplySample& sample : sampleReplies()) {
    const bool progress = std::holds_alternative<AcceptedReply>(sample.reply) ||
                          std::holds_alternative<SliceReply>(sample.reply) ||
                          std::holds_alternative<QuiltReply>(sample.reply) ||
                          std::holds_alternative<NativeReply>(sample.reply);
    EXPECT_EQ(isFinal(sample.reply), !progress) << messageType(sample.reply);
  }
}

// ---- Defaults -----------------------------------------------------------------------------

TEST(ProtocolDefaults, MinimalRenderLeavesServerFieldsAbsent) {
  const DecodedRequest decoded = decodeRequest(raw(
      R"({"type":"render","id":"a","scene":"atrium","size":[64,48],"pipeline":"deferred",
          "rail":{"views":8},"output":{"kind":"quilt","format":"exr"}})"));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  const auto& render = std::get<RenderRequest>(*decoded.message);
  EXPECT_EQ(render.width, 64);
  EXPECT_EQ(render.height, 48);
  EXPECT_FALSE(render.rail.center);
  EXPECT_FALSE(render.rail.target);
  EXPECT_FALSE(render.rail.baseline);
  EXPECT_EQ(render.rail.up, (Vec3{0, 1, 0}));
  EXPECT_EQ(render.rail.fovDeg, 40);
  EXPECT_FALSE(render.rail.focus);
  EXPECT_FALSE(render.rail.nearPlane);
  EXPECT_FALSE(render.rail.farPlane);
  EXPECT_FALSE(render.output.grid);
}

TEST(ProtocolDefaults, NullMeansAbsentForOptionalFields) {
  Json header = fullRender();
  for (const char* key :
       {"center", "target", "up", "baseline", "fov_deg", "focus", "near", "far"}) {
    header["rail"][key] = nullptr;
  }
  header["output"]["grid"] = nullptr;
  const DecodedRequest decoded = decodeRequest(message(header));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  const auto& render = std::get<RenderRequest>(*decoded.message);
  EXPECT_FALSE(render.rail.center);
  EXPECT_FALSE(render.rail.focus);
  EXPECT_EQ(render.rail.fovDeg, 40);
  EXPECT_FALSE(render.output.grid);
}

TEST(ProtocolDefaults, IntegersAreAcceptedWhereNumbersAreExpected) {
  const DecodedRequest decoded = decodeRequest(message(fullRender()));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  const auto& rail = std::get<RenderRequest>(*decoded.message).rail;
  EXPECT_EQ(rail.center, (Vec3{0, 1.5, 5}));
  EXPECT_EQ(rail.farPlane, 100.0);
}

// ---- Envelope errors ----------------------------------------------------------------------

TEST(ProtocolEnvelope, Magic) {
  const Frame ping = bytes(R"({"type":"ping","id":"p"})");
  expectError(decodeRequest({bytes("EPV2"), ping}), ErrorCode::UnsupportedVersion,
              "EPV2 is not supported", std::nullopt);
  expectError(decodeRequest({bytes("EPV0"), ping}), ErrorCode::UnsupportedVersion, "EPV0",
              std::nullopt);
  for (const char* magic : {"XXXX", "epv1", "EPV", "EPV10", "EPVx", ""}) {
    SCOPED_TRACE(magic);
    expectError(decodeRequest({bytes(magic), ping}), ErrorCode::BadRequest, "frame 0",
                std::nullopt);
  }
  expectError(decodeRequest({ping}), ErrorCode::BadRequest, "frame 0", std::nullopt);
}

TEST(ProtocolEnvelope, MissingOrEmptyFrames) {
  expectError(decodeRequest({}), ErrorCode::BadRequest, "empty message", std::nullopt);
  expectError(decodeRequest({bytes("EPV1")}), ErrorCode::BadRequest, "missing header",
              std::nullopt);
  expectError(decodeRequest(raw("")), ErrorCode::BadRequest, "header frame is empty",
              std::nullopt);
}

TEST(ProtocolEnvelope, HeaderSizeLimit) {
  // Padding inside the JSON keeps the header valid, so only its size can be the problem.
  auto sized = [](std::size_t size) {
    std::string header = R"({"type":"ping","id":"p"})";
    header.insert(header.size() - 1, std::string(size - header.size(), ' '));
    return header;
  };
  EXPECT_TRUE(decodeRequest(raw(sized(kMaxHeaderBytes))).ok());
  expectError(decodeRequest(raw(sized(kMaxHeaderBytes + 1))), ErrorCode::TooLarge,
              "header too large: needed 65537 bytes, limit 65536 bytes", std::nullopt);
}

TEST(ProtocolEnvelope, NotJsonOrNotAnObject) {
  for (const char* text : {"{not json", "{\"type\":\"ping\",\"id\":\"p\"} trailing", "nul", "{",
                           R"({"type":"ping","id":"p",})", "{'type':'ping'}"}) {
    SCOPED_TRACE(text);
    expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "not valid JSON",
                std::nullopt);
  }
  for (const char* text : {"[1,2,3]", "\"ping\"", "42", "null"}) {
    SCOPED_TRACE(text);
    expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "must be a JSON object",
                std::nullopt);
  }
}

TEST(ProtocolEnvelope, InvalidUtf8) {
  for (const char* text : {"{\"type\":\"ping\",\"id\":\"\xff\"}",
                           "{\"type\":\"ping\",\"id\":\"\xc0\xaf\"}",      // overlong '/'
                           "{\"type\":\"ping\",\"id\":\"\xed\xa0\x80\"}",  // surrogate
                           "{\"type\":\"ping\",\"id\":\"\xe2\x82\"}"}) {   // truncated
    SCOPED_TRACE(text);
    expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "not valid UTF-8",
                std::nullopt);
  }
  // A lone surrogate escape is valid UTF-8 bytes but not a Unicode string.
  expectError(decodeRequest(raw(R"({"type":"ping","id":"\ud800"})")), ErrorCode::BadRequest,
              "not valid JSON", std::nullopt);
  const DecodedRequest unicode = decodeRequest(raw("{\"type\":\"ping\",\"id\":\"caf\xc3\xa9\"}"));
  ASSERT_TRUE(unicode.ok()) << unicode.error.message;
  EXPECT_EQ(unicode.id, "caf\xc3\xa9");
}

TEST(ProtocolEnvelope, DuplicateKeysAndDeepNesting) {
  expectError(decodeRequest(raw(R"({"type":"ping","id":"a","id":"b"})")),
              ErrorCode::BadRequest, "repeats the key \"id\"", std::nullopt);
  Json render = fullRender();
  std::string text = render.dump();
  text.insert(text.find("\"views\""), "\"views\":1,");
  expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "repeats the key \"views\"",
              std::nullopt);
  const std::string deep = R"({"type":"ping","id":"p","x":)" + std::string(40, '[') +
                           std::string(40, ']') + "}";
  expectError(decodeRequest(raw(deep)), ErrorCode::BadRequest, "nests deeper", std::nullopt);
}

TEST(ProtocolEnvelope, Id) {
  expectError(decodeRequest(raw(R"({"type":"ping"})")), ErrorCode::BadRequest,
              "missing field id", std::nullopt);
  expectError(decodeRequest(raw(R"({"type":"ping","id":null})")), ErrorCode::BadRequest,
              "id must be a string, got null", std::nullopt);
  expectError(decodeRequest(raw(R"({"type":"ping","id":7})")), ErrorCode::BadRequest,
              "id must be a string, got 7", std::nullopt);
  expectError(decodeRequest(raw(R"({"type":"ping","id":""})")), ErrorCode::BadRequest,
              "id must not be empty", std::nullopt);
  expectError(decodeRequest(raw(R"({"type":"ping","id":"a\u0001"})")), ErrorCode::BadRequest,
              "control characters", std::nullopt);
  Json ping = {{"type", "ping"}, {"id", std::string(65, 'x')}};
  expectError(decodeRequest(message(ping)), ErrorCode::BadRequest,
              "id has 65 characters, at most 64", std::nullopt);
  // The limit counts code points, not bytes: 64 two-byte characters are fine.
  std::string accented;
  for (int i = 0; i < 64; ++i) accented += "\xc3\xa9";
  ping["id"] = accented;
  EXPECT_TRUE(decodeRequest(message(ping)).ok());
}

TEST(ProtocolEnvelope, TypeKeepsTheId) {
  expectError(decodeRequest(raw(R"({"id":"k"})")), ErrorCode::BadRequest,
              "missing field type", "k");
  expectError(decodeRequest(raw(R"({"type":3,"id":"k"})")), ErrorCode::BadRequest,
              "type must be a string", "k");
  expectError(decodeRequest(raw(R"({"type":"teleport","id":"k"})")), ErrorCode::BadRequest,
              "\"teleport\" is not a request type", "k");
  expectError(decodeRequest(raw(R"({"type":"pong","id":"k"})")), ErrorCode::BadRequest,
              "\"pong\" is not a request type", "k");
}

TEST(ProtocolEnvelope, UnknownFieldsAreRejectedInRequests) {
  expectError(decodeRequest(raw(R"({"type":"ping","id":"k","verbose":true})")),
              ErrorCode::BadRequest, "unknown field verbose", "k");
  Json render = fullRender();
  render["rail"]["fov"] = 30;
  expectBadField(render, "unknown field rail.fov");
  render = fullRender();
  render["output"]["quality"] = 9;
  expectBadField(render, "unknown field output.quality");
}

// ---- Field errors -------------------------------------------------------------------------

TEST(ProtocolFields, WrongTypeForEveryRenderField) {
  const Json valid = fullRender();
  ASSERT_TRUE(decodeRequest(message(valid)).ok());
  const Json flat = valid.flatten();
  std::set<std::string> containers;
  for (const auto& [pointer, value] : flat.items()) {
    if (pointer == "/type" || pointer == "/id") continue;
    SCOPED_TRACE(pointer);
    Json broken = flat;
    broken[pointer] = value.is_string() ? Json(7) : Json("7");
    expectBadField(broken.unflatten(), dottedPath(pointer) + " must be");
    for (std::size_t slash = pointer.rfind('/'); slash > 0; slash = pointer.rfind('/', slash - 1)) {
      containers.insert(pointer.substr(0, slash));
    }
  }
  for (const std::string& pointer : containers) {
    SCOPED_TRACE(pointer);
    Json broken = valid;
    broken[Json::json_pointer(pointer)] = true;
    expectBadField(broken, dottedPath(pointer) + " must be");
  }
}

TEST(ProtocolFields, MissingRequiredRenderFields) {
  for (const char* pointer :
       {"/scene", "/size", "/pipeline", "/rail", "/output", "/rail/views", "/output/kind",
        "/output/format"}) {
    SCOPED_TRACE(pointer);
    Json broken = fullRender();
    const Json::json_pointer ptr(pointer);
    broken[ptr.parent_pointer()].erase(ptr.back());
    expectBadField(broken, "missing field " + dottedPath(pointer));
  }
}

TEST(ProtocolFields, Views) {
  for (const char* views : {"1e300", "48.0", "48.5", "0", "-1", "2147483648", "\"48\"",
                            "18446744073709551616"}) {
    SCOPED_TRACE(views);
    std::string text = fullRender().dump();
    text.replace(text.find("\"views\":48"), 10, std::string("\"views\":") + views);
    expectError(decodeRequest(raw(text)), ErrorCode::BadRequest,
                "rail.views must be an integer in 1..2147483647", "r1");
  }
  Json render = fullRender();
  render["output"].erase("grid");
  render["size"] = {1, 1};
  render["rail"]["views"] = 2048;
  EXPECT_TRUE(decodeRequest(message(render)).ok());
  render["rail"]["views"] = 2049;
  expectError(decodeRequest(message(render)), ErrorCode::TooLarge,
              "rail.views too large: needed 2049 views, limit 2048 views", "r1");
  Limits limits;
  limits.maxViews = 16;
  render["rail"]["views"] = 17;
  expectError(decodeRequest(message(render), limits), ErrorCode::TooLarge,
              "needed 17 views, limit 16 views", "r1");
}

TEST(ProtocolFields, SizeAndPixelLimits) {
  for (const char* size : {"[0,10]", "[-1,10]", "[10,0]", "[1.5,10]", "[10]", "[10,10,10]",
                           "[1e300,1]", "[\"10\",10]"}) {
    SCOPED_TRACE(size);
    std::string text = fullRender().dump();
    text.replace(text.find("[420,560]"), 9, size);
    expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "size", "r1");
  }
  Limits limits;
  limits.maxPixels = 420 * 560 - 1;
  expectError(decodeRequest(message(fullRender()), limits), ErrorCode::TooLarge,
              "size too large: needed 235200 pixels, limit 235199 pixels", "r1");
  limits = {};
  limits.maxVolumePixels = 420 * 560 * 47;
  Json slices = fullRender();
  slices["output"] = {{"kind", "slices"}, {"format", "png"}};
  expectError(decodeRequest(message(slices), limits), ErrorCode::TooLarge,
              "view volume too large: needed 11289600 pixels, limit 11054400 pixels", "r1");
  // Views and pixels that overflow 64 bits when multiplied still give a clean TOO_LARGE.
  limits = {};
  limits.maxViews = limits.maxPixels = std::uint64_t{1} << 62;
  slices["size"] = {2147483647, 2147483647};
  slices["rail"]["views"] = 2147483647;
  expectError(decodeRequest(message(slices), limits), ErrorCode::TooLarge, "view volume", "r1");
}

TEST(ProtocolFields, QuiltGrid) {
  Json render = fullRender();
  render["output"]["grid"] = {6, 6};
  expectBadField(render, "output.grid 6x6 holds fewer tiles than 48 views");
  render["output"]["grid"] = {8, 0};
  expectBadField(render, "output.grid[1] must be an integer in 1..");
  render = fullRender();
  render["output"]["kind"] = "slices";
  expectBadField(render, "output.grid is only for kind quilt");
  // A sparse grid makes a quilt far bigger than the view volume; the limit covers it.
  render = fullRender();
  render["output"]["grid"] = {1000, 1000};
  expectError(decodeRequest(message(render)), ErrorCode::TooLarge, "quilt too large", "r1");
}

TEST(ProtocolFields, EnumsAndRailRanges) {
  Json render = fullRender();
  render["pipeline"] = "holographic";
  expectBadField(render, "pipeline must be one of deferred, multiview, center, dual, hierarchical");
  render = fullRender();
  render["output"]["format"] = "jpeg";
  expectBadField(render, "output.format must be one of png, exr, rgba8, got \"jpeg\"");
  render = fullRender();
  render["output"]["kind"] = "volume";
  expectBadField(render, "output.kind must be one of slices, quilt");
  const std::vector<std::pair<const char*, Json>> bad = {
      {"baseline", -0.5}, {"fov_deg", 0}, {"fov_deg", 180}, {"fov_deg", -10},
      {"focus", 0},       {"near", 0},    {"near", -1},     {"far", 0.05}};
  for (const auto& [key, value] : bad) {
    SCOPED_TRACE(std::string(key) + " = " + value.dump());
    render = fullRender();
    render["rail"][key] = value;
    expectBadField(render, std::string("rail.") + key + " must be");
  }
  render = fullRender();
  render["rail"]["center"] = {0, 0, 5, 1};
  expectBadField(render, "rail.center must be an array of 3 finite numbers, got an array of 4");
  // JSON has no infinity; a literal beyond the double range fails the whole header.
  std::string text = fullRender().dump();
  text.replace(text.find("\"baseline\":0.8"), 14, "\"baseline\":1e400");
  expectError(decodeRequest(raw(text)), ErrorCode::BadRequest, "beyond the double range",
              std::nullopt);
  render = fullRender();
  render["rail"].erase("target");
  expectBadField(render, "rail.center and rail.target go together");
  // Near and far are independent: the server derives whichever is missing.
  render = fullRender();
  render["rail"].erase("far");
  EXPECT_TRUE(decodeRequest(message(render)).ok());
}

TEST(ProtocolFields, Names) {
  Json render = fullRender();
  render["scene"] = "";
  expectBadField(render, "scene must not be empty");
  render["scene"] = std::string(129, 's');
  expectBadField(render, "scene has 129 characters, at most 128");
  render["scene"] = "tab\there";
  expectBadField(render, "scene must not contain control characters");
  expectBadField(Json{{"type", "cancel"}, {"id", "r1"}, {"target", std::string(65, 'x')}},
                 "target has 65 characters");
  expectBadField(Json{{"type", "cancel"}, {"id", "r1"}}, "missing field target");
  expectBadField(Json{{"type", "unload_scene"}, {"id", "r1"}, {"name", 5}},
                 "name must be a string");
}

// ---- load_scene ---------------------------------------------------------------------------

Json loadScene(std::initializer_list<std::pair<const std::string, Json>> fields) {
  Json header = {{"type", "load_scene"}, {"id", "r1"}, {"name", "s"}};
  for (const auto& [key, value] : fields) header[key] = value;
  return header;
}

TEST(ProtocolLoadScene, Paths) {
  for (const char* path : {"scenes/a.glb", "a..b/c.glb", "./a.glb", "dir/...", "x"}) {
    SCOPED_TRACE(path);
    const DecodedRequest decoded = decodeRequest(message(loadScene({{"path", path}})));
    ASSERT_TRUE(decoded.ok()) << decoded.error.message;
    EXPECT_EQ(std::get<LoadSceneRequest>(*decoded.message).source,
              (decltype(LoadSceneRequest::source){LoadSceneRequest::FromPath{path}}));
  }
  for (const char* path : {"..", "../x.glb", "a/../../etc/passwd", "a/..", "a\\..\\b", "..\\x"}) {
    SCOPED_TRACE(path);
    expectError(decodeRequest(message(loadScene({{"path", path}}))), ErrorCode::Forbidden,
                "path must not contain \"..\"", "r1");
  }
  for (const char* path : {"/etc/passwd", "\\\\server\\share", "C:\\scenes\\a.glb", "c:a.glb"}) {
    SCOPED_TRACE(path);
    expectError(decodeRequest(message(loadScene({{"path", path}}))), ErrorCode::Forbidden,
                "path must be relative to the scene root", "r1");
  }
  expectError(decodeRequest(message(loadScene({{"path", ""}}))), ErrorCode::BadRequest,
              "path must not be empty", "r1");
  expectError(decodeRequest(message(loadScene({{"path", std::string("a\0b", 3)}}))),
              ErrorCode::BadRequest, "path must not contain control characters", "r1");
}

TEST(ProtocolLoadScene, ExactlyOneSource) {
  expectBadField(loadScene({}), "exactly one of path, builtin, format");
  expectBadField(loadScene({{"path", "a.glb"}, {"builtin", "cube"}}), "exactly one of");
  expectBadField(loadScene({{"builtin", "cube"}, {"format", "glb"}}), "exactly one of");
  expectBadField(loadScene({{"path", "a.glb"}, {"detail", 2}}), "detail is only for builtin");
  expectBadField(loadScene({{"builtin", "atrium"}, {"detail", -1}}), "detail must be an integer");
  expectBadField(loadScene({{"builtin", "atrium"}, {"detail", 1.5}}), "detail must be an integer");
  expectBadField(loadScene({{"format", "obj"}}), "format must be \"glb\", got \"obj\"");
  // A null source counts as absent, as for every optional field.
  EXPECT_TRUE(decodeRequest(message(loadScene({{"path", "a.glb"}, {"builtin", nullptr}}))).ok());
}

TEST(ProtocolLoadScene, PayloadRules) {
  const Json glb = loadScene({{"format", "glb"}});
  expectBadField(glb, "load_scene with format glb needs a payload");
  expectError(decodeRequest(message(glb, {Frame{}})), ErrorCode::BadRequest, "needs a payload",
              "r1");
  const DecodedRequest decoded = decodeRequest(message(glb, {bytes("ab"), Frame{}, bytes("cde")}));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  EXPECT_EQ(decoded.payload, bytes("abcde"));

  expectError(decodeRequest(message(loadScene({{"path", "a.glb"}}), {bytes("x")})),
              ErrorCode::BadRequest, "load_scene takes no payload", "r1");
  // Any payload frame counts, even an empty one: the sender meant to send something.
  expectError(decodeRequest(raw(R"({"type":"ping","id":"r1"})", {Frame{}})),
              ErrorCode::BadRequest, "ping takes no payload", "r1");
  expectError(decodeRequest(message(fullRender(), {bytes("x")})), ErrorCode::BadRequest,
              "render takes no payload", "r1");

  Limits limits;
  limits.maxPayloadBytes = 4;
  expectError(decodeRequest(message(glb, {bytes("abc"), bytes("de")}), limits),
              ErrorCode::TooLarge, "payload too large: needed 5 bytes, limit 4 bytes", "r1");
  expectError(decodeRequest(message(glb, {bytes("a"), Frame(kMaxFrameBytes + 1)})),
              ErrorCode::TooLarge,
              "payload frame 3 too large: needed 16777217 bytes, limit 16777216 bytes", "r1");
}

// ---- Framing ------------------------------------------------------------------------------

TEST(ProtocolFraming, PayloadSplitsIntoFramesOfAtMostN) {
  Payload rgba(5 * 3 * 4);
  for (std::size_t i = 0; i < rgba.size(); ++i) rgba[i] = static_cast<std::uint8_t>(i);
  const SliceReply slice{4, 5, 3, ImageFormat::Rgba8};
  for (std::size_t n : {1u, 7u, 30u, 59u, 60u, 61u, 1000u}) {
    SCOPED_TRACE(n);
    const Frames frames = encodeReply("s", slice, rgba, n);
    ASSERT_EQ(frames.size(), 2 + (rgba.size() + n - 1) / n);
    std::size_t total = 0;
    for (std::size_t i = 2; i < frames.size(); ++i) {
      EXPECT_LE(frames[i].size(), n);
      EXPECT_GT(frames[i].size(), 0u);
      total += frames[i].size();
    }
    EXPECT_EQ(total, rgba.size());
    const DecodedReply decoded = decodeReply(frames);
    ASSERT_TRUE(decoded.ok()) << decoded.error.message;
    EXPECT_EQ(decoded.payload, rgba);
  }
}

TEST(ProtocolFraming, DefaultFrameSizeIs16MiB) {
  const Payload big(kMaxFrameBytes + 1, 0xAB);
  const Frames frames = encodeReply("q", QuiltReply{1, 1, 1.0, ImageFormat::Png, "_qs1x1a1"}, big);
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[2].size(), kMaxFrameBytes);
  EXPECT_EQ(frames[3].size(), 1u);
  EXPECT_EQ(decodeReply(frames).payload, big);
}

TEST(ProtocolFraming, EncoderPreconditions) {
  EXPECT_THROW(encodeRequest("p", PingRequest{}, bytes("x")), std::invalid_argument);
  EXPECT_THROW(encodeRequest("p", LoadSceneRequest{"s", LoadSceneRequest::Glb{}}),
               std::invalid_argument);
  EXPECT_THROW(encodeRequest("", PingRequest{}), std::invalid_argument);
  EXPECT_THROW(encodeRequest(std::string(65, 'x'), PingRequest{}), std::invalid_argument);
  EXPECT_THROW(encodeRequest("p", PingRequest{}, {}, 0), std::invalid_argument);
  EXPECT_THROW(encodeRequest("p", PingRequest{}, {}, kMaxFrameBytes + 1), std::invalid_argument);
  EXPECT_THROW(encodeReply(std::nullopt, PongReply{}), std::invalid_argument);
  EXPECT_THROW(encodeReply("s", SliceReply{0, 2, 2, ImageFormat::Png}), std::invalid_argument);
  EXPECT_THROW(encodeReply("s", SliceReply{0, 2, 2, ImageFormat::Rgba8}, Payload(15)),
               std::invalid_argument);
  EXPECT_THROW(encodeReply("d", DoneReply{1, 1, {{"a", 1}, {"a", 2}}}), std::invalid_argument);
  EXPECT_THROW(encodeReply("d", AcceptedReply{1}, bytes("x")), std::invalid_argument);
  ScenesReply many;
  for (int i = 0; i < 1000; ++i) many.scenes.push_back({std::string(100, 'n'), 1, 1});
  EXPECT_THROW(encodeReply("l", many), std::length_error);
}

TEST(ProtocolFraming, LongErrorMessagesAreCutAtACharacterBoundary) {
  std::string message = "x";
  for (int i = 0; i < 1000; ++i) message += "\xc3\xa9";
  const DecodedReply decoded =
      decodeReply(encodeError("e", makeError(ErrorCode::Internal, message)));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  const std::string& cut = std::get<ErrorReply>(*decoded.message).error.message;
  EXPECT_EQ(cut.size(), kMaxErrorMessageBytes - 1);  // "x" + 511 two-byte characters
  EXPECT_EQ(cut, message.substr(0, cut.size()));
}

// ---- Reply decoding -----------------------------------------------------------------------

void expectReplyError(const Frames& frames, ErrorCode code, std::string_view messagePart) {
  const DecodedReply decoded = decodeReply(frames);
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(decoded.error.code, code) << decoded.error.message;
  EXPECT_NE(decoded.error.message.find(messagePart), std::string::npos) << decoded.error.message;
}

TEST(ProtocolReplies, UnknownFieldsAreIgnored) {
  const DecodedReply decoded = decodeReply(raw(
      R"({"type":"accepted","id":"r","views":8,"eta_ms":12,"extra":{"nested":[1]}})"));
  ASSERT_TRUE(decoded.ok()) << decoded.error.message;
  EXPECT_EQ(*decoded.message, Reply(AcceptedReply{8}));
}

TEST(ProtocolReplies, MalformedReplies) {
  expectReplyError({bytes("EPV9"), bytes("{}")}, ErrorCode::UnsupportedVersion, "EPV9");
  expectReplyError(raw(R"({"type":"pong","id":null,"version":"1","gl_renderer":"x",
                               "uptime_s":1})"),
                   ErrorCode::BadRequest, "id must be a string in a pong reply");
  expectReplyError(raw(R"({"type":"accepted","id":5,"views":8})"), ErrorCode::BadRequest,
                   "id must be a string or null");
  expectReplyError(raw(R"({"type":"ping","id":"r"})"), ErrorCode::BadRequest,
                   "\"ping\" is not a reply type");
  expectReplyError(raw(R"({"type":"error","id":null,"code":"OOPS","message":"m",
                               "retryable":false})"),
                   ErrorCode::BadRequest, "code must be one of BAD_REQUEST, UNSUPPORTED_VERSION");
  expectReplyError(raw(R"({"type":"error","id":"r","code":"BUSY","message":"m"})"),
                   ErrorCode::BadRequest, "missing field retryable");
  expectReplyError(raw(R"({"type":"slice","id":"r","view":0,"width":2,"height":2,
                               "format":"png"})"),
                   ErrorCode::BadRequest, "slice needs a payload");
  expectReplyError(raw(R"({"type":"slice","id":"r","view":0,"width":2,"height":2,
                               "format":"rgba8"})",
                           {Frame(15)}),
                   ErrorCode::BadRequest, "rgba8 slice of 2x2 needs 16 payload bytes, got 15");
  expectReplyError(raw(R"({"type":"done","id":"r","views":8,"frame_ms":1,
                               "stages_ms":{"a":"fast"}})"),
                   ErrorCode::BadRequest, "stages_ms.a must be a finite number");
  expectReplyError(raw(R"({"type":"stats","id":"r","queue_depth":-1,"active":0,"scenes":0,
                               "served":0,"errors":0,"uptime_s":0})"),
                   ErrorCode::BadRequest, "queue_depth must be a non-negative integer, got -1");
  expectReplyError(raw(R"({"type":"cancelled","id":"r"})", {bytes("x")}),
                   ErrorCode::BadRequest, "cancelled takes no payload");
}

TEST(ProtocolReplies, ErrorRepliesKeepTheirRetryFlag) {
  // The server may override the table's default, e.g. INTERNAL after a lost GPU context.
  const ErrorInfo error{ErrorCode::Internal, "context lost", true};
  const DecodedReply decoded = decodeReply(encodeError("r", error));
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(std::get<ErrorReply>(*decoded.message).error, error);
}


// ---- Renderer options and device presets (issue 10) ---------------------------------------

// fullRender with every renderer option away from its default and a device preset.
Json fullRenderWithSettings() {
  Json header = fullRender();
  header["device"] = "portrait";
  header["output"]["format"] = "exr";
  header["ssao"] = true;
  header["specular"] = true;
  header["depth"] = true;
  header["max_layers"] = 4;
  header["depth_offset"] = false;
  header["layer_reduction"] = false;
  header["coalesce"] = false;
  header["interpolator"] = "geometry";
  header["acquisition"] = "single-pass";
  header["shading"] = "resolve";
  header["heuristic"] = "erosion";
  header["hole_threshold"] = 1.5;
  header["max_source_views"] = 9;
  header["fragment_budget"] = 64.5;
  header["visibility"] = true;
  return header;
}

RenderRequest decodeRender(const Json& header) {
  const DecodedRequest decoded = decodeRequest(message(header));
  EXPECT_TRUE(decoded.ok()) << decoded.error.message << "\n" << header.dump();
  if (!decoded.ok()) return {};
  return std::get<RenderRequest>(*decoded.message);
}

TEST(ProtocolSettings, AbsentOptionsTakeTheCliDefaults) {
  const RenderRequest render = decodeRender(fullRender());
  // The CLI's defaults (epivol render --help), written out so that a changed default is a test.
  EXPECT_FALSE(render.settings.ssao);
  EXPECT_FALSE(render.settings.specular);
  EXPECT_FALSE(render.settings.depth);
  EXPECT_EQ(render.settings.maxLayers, 10);
  EXPECT_TRUE(render.settings.depthOffset);
  EXPECT_TRUE(render.settings.layerReduction);
  EXPECT_TRUE(render.settings.coalesce);
  EXPECT_EQ(render.settings.interpolator, Interpolator::Compute);
  EXPECT_EQ(render.settings.acquisition, Acquisition::Auto);
  EXPECT_EQ(render.settings.fragmentBudgetMiB, 256);
  EXPECT_FALSE(render.settings.visibility);
  EXPECT_FALSE(render.device);
}

TEST(ProtocolSettings, EveryOptionIsReadAndWrittenBack) {
  const RenderRequest render = decodeRender(fullRenderWithSettings());
  const RenderSettings expected{true, true, true, 4, false, false, false, Interpolator::Geometry,
                                Acquisition::SinglePass, Shading::Resolve, Heuristic::Erosion, 1.5, 9,
                                64.5, true};
  EXPECT_EQ(render.settings, expected);
  EXPECT_EQ(render.device, "portrait");
  const Json again = headerOf(encodeRequest("r1", render));
  for (const char* key : {"ssao", "specular", "depth", "max_layers", "depth_offset",
                          "layer_reduction", "coalesce", "interpolator", "acquisition",
                          "shading", "heuristic", "hole_threshold", "max_source_views",
                          "fragment_budget", "visibility", "device"}) {
    EXPECT_EQ(again.at(key), fullRenderWithSettings().at(key)) << key;
  }
}

TEST(ProtocolSettings, WrongTypeForEveryOption) {
  const Json valid = fullRenderWithSettings();
  for (const char* key : {"ssao", "specular", "depth", "max_layers", "depth_offset",
                          "layer_reduction", "coalesce", "interpolator", "acquisition",
                          "shading", "heuristic", "hole_threshold", "max_source_views",
                          "fragment_budget", "visibility", "device"}) {
    SCOPED_TRACE(key);
    Json broken = valid;
    broken[key] = valid[key].is_string() ? Json(7) : Json("7");
    expectBadField(broken, std::string(key) + " must be");
  }
}

TEST(ProtocolSettings, RangesAndCombinations) {
  Json render = fullRenderWithSettings();
  for (int layers : {0, 65, -1}) {
    render["max_layers"] = layers;
    expectBadField(render, "max_layers must be");
  }
  render = fullRenderWithSettings();
  render["max_layers"] = 64;
  EXPECT_EQ(decodeRender(render).settings.maxLayers, 64);
  render["max_layers"] = 1.5;
  expectBadField(render, "max_layers must be");
  render = fullRenderWithSettings();
  render["fragment_budget"] = -1;
  expectBadField(render, "fragment_budget must be a number of MiB in [0, 1048576]");
  render["fragment_budget"] = 2e6;
  expectBadField(render, "fragment_budget must be a number of MiB");
  render["fragment_budget"] = 0;
  EXPECT_EQ(decodeRender(render).settings.fragmentBudgetMiB, 0);
  render = fullRenderWithSettings();
  render["interpolator"] = "fast";
  expectBadField(render, "interpolator must be one of compute, geometry, got \"fast\"");
  render = fullRenderWithSettings();
  render["acquisition"] = "single_pass";
  expectBadField(render, "acquisition must be one of auto, peel, single-pass, got \"single_pass\"");
  // Depth is a Z channel: only EXR has one.
  for (const char* format : {"png", "rgba8"}) {
    render = fullRenderWithSettings();
    render["output"]["format"] = format;
    expectBadField(render, std::string("depth needs output.format exr")); 
    render["depth"] = false;
    EXPECT_FALSE(decodeRender(render).settings.depth);
  }
}

// ---- Native output and refocus ------------------------------------------------------------

// A Looking Glass Portrait's calibration in the vendor's format, with a field Epivol ignores.
Json portraitCalibration() {
  return Json::parse(R"({"pitch": {"value": 52.58}, "slope": {"value": -7.02},
    "center": {"value": 0.43}, "DPI": {"value": 324}, "screenW": {"value": 1536},
    "screenH": {"value": 2048}, "flipImageX": {"value": 0}, "invView": {"value": 1},
    "viewCone": {"value": 40}, "serial": "LKG-P-00000"})");
}

Json nativeRender() {
  Json render = fullRender();
  render["output"] = {{"kind", "native"}, {"format", "png"}, {"calibration", portraitCalibration()}};
  return render;
}

TEST(ProtocolNative, CalibrationIsReadAsTheRendererParsesIt) {
  const RenderRequest render = decodeRender(nativeRender());
  EXPECT_EQ(render.output.kind, OutputKind::Native);
  ASSERT_TRUE(render.output.calibration);
  EXPECT_EQ(*render.output.calibration, parseCalibration(portraitCalibration().dump()));
  EXPECT_EQ(render.output.calibration->screenW, 1536);
  EXPECT_TRUE(render.output.calibration->invView);
  EXPECT_FALSE(render.refocus);
  // Written back in the vendor's format, every field {"value": ...}; the ignored one is gone.
  const Json again = headerOf(encodeRequest("r1", render));
  const Json& calibration = again.at("output").at("calibration");
  for (const char* key : {"pitch", "slope", "center", "DPI", "screenW", "screenH", "flipImageX",
                          "invView", "viewCone"}) {
    EXPECT_EQ(calibration.at(key).at("value"), portraitCalibration().at(key).at("value")) << key;
  }
  EXPECT_FALSE(calibration.contains("serial"));
}

TEST(ProtocolNative, BadCalibrationsNameTheFieldInTheCliWords) {
  // Each broken calibration gives parseCalibration's own message behind the field's path.
  const std::vector<std::pair<std::string, Json>> broken = {
      {"slope", nullptr},                      // missing
      {"pitch", Json{{"value", 0}}},           // out of range
      {"screenW", Json{{"value", 1536.5}}},    // not whole
      {"invView", Json{{"value", 2}}},         // not 0 or 1
      {"DPI", Json(324)},                      // not {"value": number}
      {"center", Json{{"value", "0.4"}}},      // not numeric
      {"viewCone", Json{{"value", 180}}}};     // out of range
  for (const auto& [key, value] : broken) {
    SCOPED_TRACE(key);
    Json render = nativeRender();
    Json& calibration = render["output"]["calibration"];
    if (value.is_null()) calibration.erase(key); else calibration[key] = value;
    std::string cliMessage;
    try {
      parseCalibration(calibration.dump());
      ADD_FAILURE() << "parseCalibration accepted it";
    } catch (const Error& e) {
      cliMessage = e.what();
    }
    ASSERT_TRUE(cliMessage.starts_with("calibration: field '" + key + "'")) << cliMessage;
    expectBadField(render, "output." + cliMessage);
  }
  Json render = nativeRender();
  render["output"]["calibration"] = "portrait.json";
  expectBadField(render, "output.calibration must be the panel's calibration object, got a string");
  render["output"].erase("calibration");
  expectBadField(render, "output.calibration is required with kind native");
  render = fullRender();
  render["output"]["calibration"] = portraitCalibration();
  expectBadField(render, "output.calibration is only for kind native");
  render = nativeRender();
  render["output"]["grid"] = {8, 6};
  expectBadField(render, "output.grid is only for kind quilt");
  render = nativeRender();
  render["output"]["format"] = "exr";
  render["depth"] = true;
  expectBadField(render, "a native image has no Z channel");
  render["depth"] = false;
  EXPECT_EQ(decodeRender(render).output.format, ImageFormat::Exr);
}

TEST(ProtocolNative, PanelPixelsCountAgainstTheLimit) {
  Limits limits;
  limits.maxVolumePixels = 1536 * 2048 - 1;
  Json render = nativeRender();
  render["size"] = {16, 16};
  render["rail"]["views"] = 4;
  render.erase("pipeline");
  render["pipeline"] = "deferred";
  expectError(decodeRequest(message(render), limits), ErrorCode::TooLarge,
              "native image too large: needed 3145728 pixels, limit 3145727 pixels", "r1");
  limits.maxVolumePixels = 1536 * 2048;
  EXPECT_TRUE(decodeRequest(message(render), limits).ok());
}

TEST(ProtocolNative, RefocusIsAPositiveDistanceForEveryKind) {
  for (Json render : {fullRender(), nativeRender()}) {
    render["refocus"] = 14;
    EXPECT_EQ(decodeRender(render).refocus, 14.0);
    EXPECT_EQ(headerOf(encodeRequest("r1", decodeRender(render))).at("refocus"), 14.0);
    render["output"] = {{"kind", "slices"}, {"format", "rgba8"}};
    EXPECT_EQ(decodeRender(render).refocus, 14.0);
    render["refocus"] = nullptr;
    EXPECT_FALSE(decodeRender(render).refocus);
    for (const Json& bad : {Json(0), Json(-3), Json(-1e-300)}) {
      render["refocus"] = bad;
      expectBadField(render, "refocus must be a number greater than 0, got " + bad.dump());
    }
    for (const Json& bad : {Json("14"), Json(true)}) {
      render["refocus"] = bad;
      expectBadField(render, "refocus must be a finite number");
    }
  }
  EXPECT_FALSE(headerOf(encodeRequest("r1", decodeRender(fullRender()))).contains("refocus"));
}

TEST(ProtocolNative, RawNativeImagesHaveOneValidSize) {
  const Frames frames = encodeReply("r1", NativeReply{3, 2, ImageFormat::Png}, bytes("short"));
  Frames wrong = frames;
  Json header = headerOf(frames);
  header["format"] = "rgba8";
  wrong[1] = bytes(header.dump());
  const DecodedReply decoded = decodeReply(wrong);
  ASSERT_FALSE(decoded.ok());
  EXPECT_NE(decoded.error.message.find("rgba8 native image of 3x2 needs 24 payload bytes, got 5"),
            std::string::npos)
      << decoded.error.message;
  EXPECT_THROW(encodeReply("r1", NativeReply{3, 2, ImageFormat::Png}), std::invalid_argument);
}

TEST(ProtocolDevices, TableIsConsistent) {
  std::set<std::string_view> names;
  ASSERT_GE(devicePresets().size(), 5u);
  for (const DevicePreset& d : devicePresets()) {
    SCOPED_TRACE(std::string(d.name));
    EXPECT_TRUE(names.insert(d.name).second) << "duplicate name";
    EXPECT_EQ(d.views, d.cols * d.rows);
    // Tiles fill the vendor's quilt to within one tile of rounding.
    EXPECT_LE(d.cols * d.tileWidth, d.quiltWidth);
    EXPECT_GT(d.cols * (d.tileWidth + 1), d.quiltWidth);
    EXPECT_LE(d.rows * d.tileHeight, d.quiltHeight);
    EXPECT_GT(d.rows * (d.tileHeight + 1), d.quiltHeight);
    EXPECT_GT(d.aspect, 0);
    EXPECT_GT(d.viewConeDeg, 0);
    EXPECT_LT(d.viewConeDeg, 180);
    EXPECT_EQ(findDevice(d.name), &d);
    EXPECT_NE(deviceNameList().find(d.name), std::string_view::npos);
  }
  EXPECT_EQ(findDevice("nope"), nullptr);
}

TEST(ProtocolDevices, TheIssuesDisplays) {
  struct Want {
    const char* name;
    int cols, rows, quilt, views;
  };
  for (const Want& w : {Want{"portrait", 8, 6, 3360, 48}, Want{"go", 11, 6, 4092, 66},
                        Want{"16in", 5, 9, 4096, 45}, Want{"32in", 5, 9, 8192, 45},
                        Want{"16in-spatial", 7, 7, 5999, 49}}) {
    SCOPED_TRACE(w.name);
    const DevicePreset* d = findDevice(w.name);
    ASSERT_NE(d, nullptr);
    EXPECT_EQ(d->cols, w.cols);
    EXPECT_EQ(d->rows, w.rows);
    EXPECT_EQ(d->quiltWidth, w.quilt);
    EXPECT_EQ(d->quiltHeight, w.quilt);
    EXPECT_EQ(d->views, w.views);
  }
  EXPECT_EQ(findDevice("portrait")->tileWidth, 420);
  EXPECT_EQ(findDevice("portrait")->tileHeight, 560);
}

TEST(ProtocolDevices, PresetFillsWhatTheRequestLeavesOut) {
  for (const DevicePreset& d : devicePresets()) {
    SCOPED_TRACE(std::string(d.name));
    Json header = Json::parse(R"({"type": "render", "id": "r1", "scene": "s",
        "pipeline": "dual", "output": {"kind": "quilt", "format": "png"}})");
    header["device"] = d.name;
    const RenderRequest render = decodeRender(header);  // no size, no rail
    EXPECT_EQ(render.width, d.tileWidth);
    EXPECT_EQ(render.height, d.tileHeight);
    EXPECT_EQ(render.rail.views, d.views);
    ASSERT_TRUE(render.output.grid);
    EXPECT_EQ(render.output.grid->cols, d.cols);
    EXPECT_EQ(render.output.grid->rows, d.rows);
    EXPECT_FALSE(render.rail.viewConeDeg) << "no focus, no cone";
    EXPECT_DOUBLE_EQ(viewAspect(render), d.aspect);
    // Written out in full, it decodes to the same request.
    const DecodedRequest again = decodeRequest(encodeRequest("r1", render));
    ASSERT_TRUE(again.ok()) << again.error.message;
    EXPECT_EQ(std::get<RenderRequest>(*again.message), render);
  }
}

TEST(ProtocolDevices, ExplicitFieldsOverrideThePreset) {
  Json header = Json::parse(R"({"type": "render", "id": "r1", "scene": "s", "device": "portrait",
      "size": [42, 56], "pipeline": "dual", "rail": {"views": 24},
      "output": {"kind": "quilt", "format": "png"}})");
  RenderRequest render = decodeRender(header);
  EXPECT_EQ(render.width, 42);
  EXPECT_EQ(render.height, 56);
  EXPECT_EQ(render.rail.views, 24);
  ASSERT_TRUE(render.output.grid) << "8x6 still holds 24 views";
  EXPECT_EQ(render.output.grid->cols, 8);
  header["rail"]["views"] = 60;  // more than 8x6 holds: the server's grid for 60 views
  EXPECT_FALSE(decodeRender(header).output.grid);
  header["output"]["grid"] = {10, 6};
  EXPECT_EQ(decodeRender(header).output.grid, (Grid{10, 6}));
  header["output"] = {{"kind", "slices"}, {"format", "png"}};
  EXPECT_FALSE(decodeRender(header).output.grid) << "slices have no grid";
  EXPECT_DOUBLE_EQ(viewAspect(decodeRender(header)), 0.75);
  header.erase("device");
  header["size"] = {40, 80};
  EXPECT_DOUBLE_EQ(viewAspect(decodeRender(header)), 0.5) << "without a device, W / H";
}

TEST(ProtocolDevices, ViewCone) {
  Json header = Json::parse(R"({"type": "render", "id": "r1", "scene": "s", "device": "go",
      "pipeline": "dual", "rail": {"focus": 4}, "output": {"kind": "quilt", "format": "png"}})");
  EXPECT_EQ(decodeRender(header).rail.viewConeDeg, findDevice("go")->viewConeDeg);
  header["rail"]["view_cone"] = 30;
  EXPECT_EQ(decodeRender(header).rail.viewConeDeg, 30.0);
  header["rail"].erase("view_cone");
  header["rail"]["baseline"] = 0.5;
  EXPECT_FALSE(decodeRender(header).rail.viewConeDeg) << "an explicit baseline wins";
  header["rail"]["view_cone"] = 30;
  expectBadField(header, "rail.view_cone and rail.baseline both set the baseline");
  header["rail"].erase("baseline");
  header["rail"].erase("focus");
  expectBadField(header, "rail.view_cone needs rail.focus");
  header["rail"]["focus"] = 4;
  for (double cone : {0.0, 180.0, -5.0}) {
    header["rail"]["view_cone"] = cone;
    expectBadField(header, "rail.view_cone must be a number in (0, 180)");
  }
}

TEST(ProtocolDevices, UnknownDeviceListsThePresets) {
  Json header = fullRenderWithSettings();
  header["device"] = "hololamp";
  expectBadField(header, "device must be one of portrait, go, 16in, 32in, 16in-spatial, got "
                         "\"hololamp\"");
  header = fullRender();
  header.erase("size");
  expectBadField(header, "missing field size");
  header = fullRender();
  header["rail"].erase("views");
  expectBadField(header, "missing field rail.views");
}

// Piecewise specular on the wire: spec_mode and spec_splits are read, written back and bounded,
// and piecewise without specular is refused naming the field.
TEST(ProtocolSettings, SpecularModeAndSplits) {
  Json render = fullRender();
  EXPECT_EQ(decodeRender(render).settings.specMode, SpecMode::Fragment);
  EXPECT_EQ(decodeRender(render).settings.specSplits, 4);
  render["specular"] = true;
  render["spec_mode"] = "piecewise";
  render["spec_splits"] = 8;
  const RenderRequest decoded = decodeRender(render);
  EXPECT_EQ(decoded.settings.specMode, SpecMode::Piecewise);
  EXPECT_EQ(decoded.settings.specSplits, 8);
  const Json again = headerOf(encodeRequest("r1", decoded));
  EXPECT_EQ(again.at("spec_mode"), "piecewise");
  EXPECT_EQ(again.at("spec_splits"), 8);
  EXPECT_EQ(decodeRender(again).settings, decoded.settings);
  for (int splits : {0, 33, -1}) {
    render["spec_splits"] = splits;
    expectBadField(render, "spec_splits must be");
  }
  render["spec_splits"] = 32;
  EXPECT_EQ(decodeRender(render).settings.specSplits, 32);
  render["spec_splits"] = 2.5;
  expectBadField(render, "spec_splits must be");
  render["spec_splits"] = 8;
  render["spec_mode"] = "vertex";
  expectBadField(render, "spec_mode must be");
  render["spec_mode"] = "piecewise";
  render["specular"] = false;
  expectBadField(render, "spec_mode \"piecewise\" needs specular true");
  render.erase("specular");
  expectBadField(render, "needs specular true");
}

// Coverage extent on the wire: coverage is read, written back, defaults to auto and names its
// values when wrong.
TEST(ProtocolSettings, Coverage) {
  Json render = fullRender();
  EXPECT_EQ(decodeRender(render).settings.coverage, Coverage::Auto);
  for (const auto& [name, value] : {std::pair{"point", Coverage::Point}, std::pair{"extent", Coverage::Extent},
                                    std::pair{"auto", Coverage::Auto}}) {
    render["coverage"] = name;
    const RenderRequest decoded = decodeRender(render);
    EXPECT_EQ(decoded.settings.coverage, value) << name;
    const Json again = headerOf(encodeRequest("r1", decoded));
    EXPECT_EQ(again.at("coverage"), name);
    EXPECT_EQ(decodeRender(again).settings, decoded.settings);
  }
  render["coverage"] = "edges";
  expectBadField(render, "coverage must be");
  render["coverage"] = 1;
  expectBadField(render, "coverage must be");
}

}  // namespace
}  // namespace epivol::protocol
