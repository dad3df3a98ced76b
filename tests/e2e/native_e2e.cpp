// A lenticular panel's native image and refocus after render on the wire (protocol/README.md,
// render: output.kind "native", refocus): the real daemon must give what the offline CLI gives
// for the same request, refocus must change what is read, and a bad calibration is refused
// before `accepted` with the CLI's words.
#include <gtest/gtest.h>

#include <algorithm>

#include "DaemonFixture.h"
#include "epivol/ImageIO.h"

namespace epivol::e2e {
namespace {

using protocol::ImageFormat;
using protocol::OutputKind;

// A small panel, so llvmpipe interleaves it in milliseconds; invView and a negative slope as on a
// Looking Glass Portrait. Vendor format, with a field Epivol ignores.
constexpr const char* kCalibration = R"({"pitch": {"value": 50.0}, "slope": {"value": -7.0},
  "center": {"value": 0.3}, "DPI": {"value": 324.0}, "screenW": {"value": 64},
  "screenH": {"value": 48}, "flipImageX": {"value": 0}, "invView": {"value": 1},
  "viewCone": {"value": 40}, "serial": "test-panel"})";

// One rail, said in full both ways, so the CLI and the daemon frame nothing themselves.
const std::vector<std::string> kCliRail = {"--scene", "builtin:cube", "--detail", "0",
                                           "--views", "8", "--size", "32x24", "--camera", "0.3,0.4,6",
                                           "--target", "0,0,0", "--baseline", "1.2", "--near", "1",
                                           "--far", "20", "--quilt-grid", "4x2"};

protocol::RenderRequest railRequest(protocol::Pipeline pipeline) {
  protocol::RenderRequest request;
  request.scene = "cube";
  request.width = 32;
  request.height = 24;
  request.pipeline = pipeline;
  request.rail.views = 8;
  request.rail.center = protocol::Vec3{0.3, 0.4, 6};
  request.rail.target = protocol::Vec3{0, 0, 0};
  request.rail.baseline = 1.2;
  request.rail.nearPlane = 1;
  request.rail.farPlane = 20;
  return request;
}

// Bytes that differ between two decoded images of one size (8-bit RGBA).
std::size_t differing(const Image8& a, const Image8& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  std::size_t count = 0;
  for (std::size_t i = 0; i < std::min(a.rgba.size(), b.rgba.size()); ++i) count += a.rgba[i] != b.rgba[i];
  return count + std::max(a.rgba.size(), b.rgba.size()) - std::min(a.rgba.size(), b.rgba.size());
}

class Native : public ::testing::Test {
 protected:
  void SetUp() override {
    as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube", 0)));
    writeText(daemon.dir() / "cal.json", kCalibration);
  }

  // The offline CLI in the daemon's folder, with the common rail and `args`.
  void cli(std::vector<std::string> args) const {
    std::vector<std::string> argv = {(binDir() / "epivol").string(), "render", "--quiet"};
    argv.insert(argv.end(), kCliRail.begin(), kCliRail.end());
    argv.insert(argv.end(), args.begin(), args.end());
    const CommandResult r = runCommand(argv, 120s);
    ASSERT_EQ(r.exitCode, 0) << r.output;
  }

  RenderResult render(const protocol::RenderRequest& request) {
    const std::string id = "r" + std::to_string(++next_);
    client.send(id, request);
    RenderResult result = collectRender(client, id);
    if (result.error()) ADD_FAILURE() << result.error()->message;
    return result;
  }

  // The native image of a render: exactly one `native` message, then done.
  std::pair<protocol::NativeReply, protocol::Payload> native(const protocol::RenderRequest& request) {
    const std::string id = "n" + std::to_string(++next_);
    client.send(id, request);
    std::optional<std::pair<protocol::NativeReply, protocol::Payload>> image;
    bool accepted = false;
    while (true) {
      protocol::DecodedReply reply = client.receive(60s);
      EXPECT_EQ(reply.id, id);
      if (std::holds_alternative<protocol::AcceptedReply>(*reply.message)) {
        accepted = true;
      } else if (const auto* n = std::get_if<protocol::NativeReply>(&*reply.message)) {
        EXPECT_FALSE(image) << "a second native message";
        image.emplace(*n, std::move(reply.payload));
      } else {
        const auto& done = as<protocol::DoneReply>(reply);
        EXPECT_EQ(done.views, 8);
        break;
      }
    }
    EXPECT_TRUE(accepted);
    if (!image) throw std::runtime_error("no native message before done");
    return *image;
  }

  static protocol::RenderRequest nativeRequest(protocol::Pipeline pipeline, ImageFormat format) {
    protocol::RenderRequest request = railRequest(pipeline);
    request.output.kind = OutputKind::Native;
    request.output.format = format;
    request.output.calibration = parseCalibration(kCalibration);
    return request;
  }

  Daemon daemon;
  Client client{daemon.endpoint()};
  int next_ = 0;
};

TEST_F(Native, DaemonsImageIsTheClisForTheSameRequest) {
  const fs::path dir = daemon.dir();
  cli({"--pipeline", "dual", "--calibration", (dir / "cal.json").string(), "--native",
       (dir / "cli.png").string()});
  const Image8 cliImage = decodePng(readFile(dir / "cli.png"));
  ASSERT_EQ(cliImage.width, 64);
  ASSERT_EQ(cliImage.height, 48);

  const auto [reply, payload] = native(nativeRequest(protocol::Pipeline::Dual, ImageFormat::Png));
  EXPECT_EQ(reply.width, 64);
  EXPECT_EQ(reply.height, 48);
  EXPECT_EQ(reply.format, ImageFormat::Png);
  const Image8 daemonImage = decodePng(payload);
  // The same renderer, rail, options and interleave: identical pixels, not merely close.
  EXPECT_EQ(differing(daemonImage, cliImage), 0u);
  // Not a blank panel that would equal any other blank panel.
  const auto lit = std::count_if(daemonImage.rgba.begin(), daemonImage.rgba.end(),
                                 [](std::uint8_t v) { return v > 16; });
  EXPECT_GT(lit, 64 * 48 / 4);

  // EXR too, and rgba8 as raw pixels of the panel's size.
  const auto [exr, exrBytes] = native(nativeRequest(protocol::Pipeline::Dual, ImageFormat::Exr));
  EXPECT_EQ(exr.format, ImageFormat::Exr);
  const ImageF exrImage = decodeExr(exrBytes);
  EXPECT_EQ(exrImage.width, 64);
  EXPECT_EQ(exrImage.height, 48);
  const auto [raw, rawBytes] = native(nativeRequest(protocol::Pipeline::Dual, ImageFormat::Rgba8));
  ASSERT_EQ(rawBytes.size(), 64u * 48 * 4);
  EXPECT_TRUE(std::equal(rawBytes.begin(), rawBytes.end(), cliImage.rgba.begin()));

  // epivol-client --calibration --native writes the same image.
  const CommandResult r = daemon.client(
      {"render", "--scene", "cube", "--pipeline", "dual", "--views", "8", "--size", "32x24",
       "--camera", "0.3,0.4,6", "--target", "0,0,0", "--baseline", "1.2", "--near", "1", "--far",
       "20", "--calibration", (dir / "cal.json").string(), "--native", (dir / "client.png").string()});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_NE(r.output.find("wrote " + (dir / "client.png").string()), std::string::npos) << r.output;
  EXPECT_EQ(differing(decodePng(readFile(dir / "client.png")), cliImage), 0u);
}

TEST_F(Native, RefocusChangesWhatIsReadAndMatchesTheCli) {
  const fs::path dir = daemon.dir();
  cli({"--pipeline", "deferred", "--refocus", "4", "--quilt", (dir / "cli.png").string()});
  const Image8 cliQuilt = decodePng(readFile(dir / "cli_qs4x2a1.3333.png"));

  protocol::RenderRequest request = railRequest(protocol::Pipeline::Deferred);
  request.output = {OutputKind::Quilt, ImageFormat::Png, protocol::Grid{4, 2}};
  const RenderResult plain = render(request);
  request.refocus = 4;
  const RenderResult refocused = render(request);
  ASSERT_TRUE(plain.quilt);
  ASSERT_TRUE(refocused.quilt);
  const Image8 plainQuilt = decodePng(plain.quilt->second);
  const Image8 refocusedQuilt = decodePng(refocused.quilt->second);
  // A parallel rail refocused to 4 units shifts the end views by about 5 pixels (32 px views,
  // baseline 1.2, fov 40); only the cube's edges move over the flat background, so a few
  // percent of the bytes change (642 of 24576 measured), not a handful.
  EXPECT_GT(differing(plainQuilt, refocusedQuilt), plainQuilt.rgba.size() / 100)
      << "refocus did not reach the quilt";
  EXPECT_EQ(differing(refocusedQuilt, cliQuilt), 0u) << "the daemon's refocus is not the CLI's";

  // Slices and the native image are refocused too, and slices agree with the quilt's tiles.
  request.output = {OutputKind::Slices, ImageFormat::Rgba8, std::nullopt};
  request.refocus.reset();
  const RenderResult plainSlices = render(request);
  request.refocus = 4;
  const RenderResult slices = render(request);
  ASSERT_EQ(slices.slices.size(), 8u);
  ASSERT_EQ(plainSlices.slices.size(), 8u);
  EXPECT_NE(slices.slices[0].second, plainSlices.slices[0].second) << "refocus did not reach slices";
  // View 0 is the bottom-left tile of the 4x2 quilt (rows stored top-down).
  const auto& view0 = slices.slices[0].second;
  std::size_t tileDiffers = 0;
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 32 * 4; ++x)
      tileDiffers += view0[static_cast<std::size_t>(y * 32 * 4 + x)] !=
                     refocusedQuilt.rgba[static_cast<std::size_t>((24 + y) * 128 * 4 + x)];
  EXPECT_EQ(tileDiffers, 0u);

  const auto plainNative = native(nativeRequest(protocol::Pipeline::Deferred, ImageFormat::Png));
  protocol::RenderRequest refocusedRequest = nativeRequest(protocol::Pipeline::Deferred, ImageFormat::Png);
  refocusedRequest.refocus = 4;
  const auto refocusedNative = native(refocusedRequest);
  EXPECT_GT(differing(decodePng(plainNative.second), decodePng(refocusedNative.second)), 0u)
      << "refocus did not reach the native image";
  cli({"--pipeline", "deferred", "--refocus", "4", "--calibration", (dir / "cal.json").string(),
       "--native", (dir / "cli-native.png").string()});
  EXPECT_EQ(differing(decodePng(refocusedNative.second), decodePng(readFile(dir / "cli-native.png"))), 0u);
}

// A request header as JSON text: the typed encoder only writes valid calibrations.
std::string nativeHeader(const std::string& id, const std::string& calibration) {
  return R"({"type": "render", "id": ")" + id +
         R"(", "scene": "cube", "size": [32, 24], "pipeline": "center", "rail": {"views": 4},
           "output": {"kind": "native", "format": "png")" +
         (calibration.empty() ? std::string() : ", \"calibration\": " + calibration) + "}}";
}

TEST_F(Native, BadCalibrationIsBadRequestBeforeAccepted) {
  std::string noSlope = kCalibration;
  noSlope.replace(noSlope.find(R"("slope": {"value": -7.0},)"), std::string(R"("slope": {"value": -7.0},)").size(), "");
  std::string halfPixel = kCalibration;
  halfPixel.replace(halfPixel.find(R"({"value": 64})"), std::string(R"({"value": 64})").size(), R"({"value": 64.5})");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {noSlope, "output.calibration: field 'slope' is missing (expected {\"value\": number})"},
      {halfPixel, "output.calibration: field 'screenW' must be a whole number of pixels in 1..16384"},
      {"", "output.calibration is required with kind native"},
      {"[1, 2]", "output.calibration must be the panel's calibration object"}};
  int n = 0;
  for (const auto& [calibration, message] : cases) {
    const std::string id = "bad" + std::to_string(++n);
    client.sendText({"EPV1", nativeHeader(id, calibration)});
    const RenderResult result = collectRender(client, id);
    ASSERT_NE(result.error(), nullptr) << message;
    EXPECT_EQ(result.error()->code, protocol::ErrorCode::BadRequest);
    EXPECT_NE(result.error()->message.find(message), std::string::npos) << result.error()->message;
    EXPECT_FALSE(result.accepted);
  }
  // A good one on the same connection is accepted and rendered.
  client.sendText({"EPV1", nativeHeader("good", kCalibration)});
  const RenderResult good = collectRender(client, "good");
  EXPECT_TRUE(good.accepted);
  EXPECT_EQ(good.error(), nullptr);

  // epivol-client checks the file before it sends anything, with the CLI's message.
  writeText(daemon.dir() / "noslope.json", noSlope);
  const CommandResult r = daemon.client({"render", "--scene", "cube", "--views", "4", "--size", "32x24",
                                         "--calibration", (daemon.dir() / "noslope.json").string(),
                                         "--native", (daemon.dir() / "p.png").string()});
  EXPECT_EQ(r.exitCode, 1) << r.output;
  EXPECT_NE(r.output.find("calibration: field 'slope' is missing"), std::string::npos) << r.output;
  const CommandResult lone = daemon.client({"render", "--scene", "cube", "--views", "4", "--native",
                                            (daemon.dir() / "p.png").string()});
  EXPECT_EQ(lone.exitCode, 1) << lone.output;
  EXPECT_NE(lone.output.find("--native needs --calibration"), std::string::npos) << lone.output;
}

TEST(NativeLimits, ThePanelsHostBytesCountBeforeAccepted) {
  // 12 MiB of host memory: 4 views of 32 x 24 fit easily; a 1024 x 1024 panel needs 16 MiB for
  // its float image alone, so it must be refused from the request, before `accepted`.
  Daemon daemon(Daemon::Options{.args = {"--host-budget", "12MiB"}});
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube", 0)));
  protocol::RenderRequest request = tinyRender("cube", 4);
  client.send("small", request);
  EXPECT_EQ(collectRender(client, "small").error(), nullptr);

  Calibration panel = parseCalibration(kCalibration);
  panel.screenW = 1024;
  panel.screenH = 1024;
  request.output = {OutputKind::Native, ImageFormat::Png, std::nullopt, panel};
  client.send("panel", request);
  const RenderResult refused = collectRender(client, "panel");
  ASSERT_NE(refused.error(), nullptr);
  EXPECT_EQ(refused.error()->code, protocol::ErrorCode::TooLarge);
  EXPECT_NE(refused.error()->message.find("render host memory too large"), std::string::npos)
      << refused.error()->message;
  EXPECT_FALSE(refused.accepted);
  panel.screenW = panel.screenH = 128;  // 256 KiB: fits
  request.output.calibration = panel;
  client.send("fits", request);
  EXPECT_EQ(collectRender(client, "fits").error(), nullptr);
}

}  // namespace
}  // namespace epivol::e2e
