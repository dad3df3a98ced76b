// Every EPV1 message type against the real daemon: each request's replies, their fields, and
// image payloads that decode to the sizes asked for.
#include <gtest/gtest.h>

#include "DaemonFixture.h"
#include "epivol/ImageIO.h"

namespace epivol::e2e {
namespace {

using protocol::ImageFormat;
using protocol::OutputKind;

class Messages : public ::testing::Test {
 protected:
  void SetUp() override {
    as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  }
  Daemon daemon;
  Client client{daemon.endpoint()};
};

TEST_F(Messages, PingAnswersVersionRendererAndUptime) {
  const protocol::DecodedReply reply = client.call("p", protocol::PingRequest{});
  const auto& pong = as<protocol::PongReply>(reply);
  EXPECT_EQ(pong.version, "0.1.0");
  // llvmpipe here, a GPU's name elsewhere; never empty.
  EXPECT_FALSE(pong.glRenderer.empty());
  EXPECT_GT(pong.uptimeS, 0.0);  // the daemon started before it answered
  EXPECT_LT(pong.uptimeS, 60);
}

TEST_F(Messages, LoadListUnloadRoundTrip) {
  const auto loaded =
      as<protocol::SceneLoadedReply>(client.call("1", builtinLoad("atrium", "atrium")));
  EXPECT_EQ(loaded.scene.name, "atrium");
  EXPECT_GT(loaded.scene.triangles, 10000u);  // detail 0 is about 20k triangles
  EXPECT_GT(loaded.scene.gpuBytes, 0u);

  // Loading the same source under the same name again is a no-op (a client's retry) ...
  EXPECT_EQ(as<protocol::SceneLoadedReply>(client.call("2", builtinLoad("atrium", "atrium"))).scene,
            loaded.scene);
  // ... a different source under a taken name is refused.
  EXPECT_EQ(errorOf(client.call("3", builtinLoad("atrium", "cube"))).code, ErrorCode::BadRequest);

  const auto scenes = as<protocol::ScenesReply>(client.call("4", protocol::ListScenesRequest{}));
  ASSERT_EQ(scenes.scenes.size(), 2u);
  EXPECT_EQ(scenes.scenes[0], loaded.scene);  // sorted by name
  EXPECT_EQ(scenes.scenes[1].name, "cube");

  as<protocol::SceneUnloadedReply>(client.call("5", protocol::UnloadSceneRequest{"atrium"}));
  EXPECT_EQ(errorOf(client.call("6", protocol::UnloadSceneRequest{"atrium"})).code,
            ErrorCode::NotFound);
  EXPECT_EQ(
      as<protocol::ScenesReply>(client.call("7", protocol::ListScenesRequest{})).scenes.size(), 1u);
}

TEST_F(Messages, LoadsFromPathUnderTheRootAndFromUpload) {
  const std::vector<std::uint8_t> glb = triangleGlb();
  std::ofstream(daemon.sceneRoot() / "tri.glb", std::ios::binary)
      .write(reinterpret_cast<const char*>(glb.data()), static_cast<std::streamsize>(glb.size()));
  const auto fromPath = as<protocol::SceneLoadedReply>(client.call(
      "1", protocol::LoadSceneRequest{"file", protocol::LoadSceneRequest::FromPath{"tri.glb"}}));
  EXPECT_EQ(fromPath.scene.triangles, 1u);
  const auto uploaded = as<protocol::SceneLoadedReply>(client.call(
      "2", protocol::LoadSceneRequest{"upload", protocol::LoadSceneRequest::Glb{}}, glb));
  EXPECT_EQ(uploaded.scene.triangles, 1u);
  const RenderResult render = [&] {
    client.send("3", tinyRender("upload", 2));
    return collectRender(client, "3");
  }();
  EXPECT_EQ(render.error(), nullptr);
  EXPECT_EQ(render.slices.size(), 2u);
}

TEST_F(Messages, SlicesStreamInViewOrderWithExactSizes) {
  for (const ImageFormat format : {ImageFormat::Rgba8, ImageFormat::Png, ImageFormat::Exr}) {
    const std::string id = "slices-" + std::string(protocol::wireName(format));
    client.send(id, tinyRender("cube", 5, OutputKind::Slices, format));
    const RenderResult result = collectRender(client, id);
    ASSERT_EQ(result.error(), nullptr) << result.error()->message;
    ASSERT_TRUE(result.accepted);
    EXPECT_EQ(result.accepted->views, 5);
    ASSERT_EQ(result.slices.size(), 5u);
    for (int view = 0; view < 5; ++view) {
      const auto& [slice, payload] = result.slices[view];
      EXPECT_EQ(slice.view, view);
      EXPECT_EQ(slice.width, 32);
      EXPECT_EQ(slice.height, 24);
      EXPECT_EQ(slice.format, format);
      if (format == ImageFormat::Rgba8) {
        EXPECT_EQ(payload.size(), 32u * 24 * 4);
      } else if (format == ImageFormat::Png) {
        const Image8 image = decodePng(payload);
        EXPECT_EQ(image.width, 32);
        EXPECT_EQ(image.height, 24);
      } else {
        const ImageF image = decodeExr(payload);
        EXPECT_EQ(image.width, 32);
        EXPECT_EQ(image.height, 24);
      }
    }
    const auto& done = as<protocol::DoneReply>(result.final);
    EXPECT_EQ(done.views, 5);
    EXPECT_GT(done.frameMs, 0);
    ASSERT_FALSE(done.stagesMs.empty());
    EXPECT_EQ(done.stagesMs.back().first, "output");
  }
}

TEST_F(Messages, QuiltIsOneImageOfTheGrid) {
  protocol::RenderRequest request = tinyRender("cube", 6, OutputKind::Quilt, ImageFormat::Png);
  client.send("q1", request);
  const RenderResult byDefault = collectRender(client, "q1");
  ASSERT_TRUE(byDefault.quilt);
  const auto& [quilt, payload] = *byDefault.quilt;
  EXPECT_GE(quilt.cols * quilt.rows, 6);
  EXPECT_DOUBLE_EQ(quilt.aspect, 32.0 / 24.0);
  EXPECT_EQ(quilt.suffix,
            "_qs" + std::to_string(quilt.cols) + "x" + std::to_string(quilt.rows) + "a1.3333");
  const Image8 image = decodePng(payload);
  EXPECT_EQ(image.width, quilt.cols * 32);
  EXPECT_EQ(image.height, quilt.rows * 24);
  as<protocol::DoneReply>(byDefault.final);

  request.output.grid = protocol::Grid{3, 3};
  request.output.format = ImageFormat::Rgba8;
  client.send("q2", request);
  const RenderResult withGrid = collectRender(client, "q2");
  ASSERT_TRUE(withGrid.quilt);
  EXPECT_EQ(withGrid.quilt->first.cols, 3);
  EXPECT_EQ(withGrid.quilt->first.rows, 3);
  EXPECT_EQ(withGrid.quilt->second.size(), 3u * 32 * 3 * 24 * 4);
}

TEST_F(Messages, EveryPipelineRenders) {
  for (const protocol::Pipeline pipeline :
       {protocol::Pipeline::Deferred, protocol::Pipeline::Multiview, protocol::Pipeline::Center,
        protocol::Pipeline::Dual}) {
    protocol::RenderRequest request = tinyRender("cube", 3);
    request.pipeline = pipeline;
    const std::string id(protocol::wireName(pipeline));
    client.send(id, request);
    const RenderResult result = collectRender(client, id);
    EXPECT_EQ(result.error(), nullptr) << id;
    EXPECT_EQ(result.slices.size(), 3u) << id;
  }
}

TEST_F(Messages, ExplicitRailIsUsed) {
  // The cube sits at the origin: the centre pixel is opaque looking at it and transparent
  // looking away from it, which the framing the server picks by default would never do.
  const auto centreAlpha = [&](const protocol::Vec3& target) {
    protocol::RenderRequest request = tinyRender("cube", 2);
    request.rail.center = protocol::Vec3{0, 0, 6};
    request.rail.target = target;
    request.rail.baseline = 0.5;
    request.rail.focus = 6;
    request.rail.nearPlane = 0.5;
    request.rail.farPlane = 20;
    client.send("r", request);
    const RenderResult result = collectRender(client, "r");
    if (result.error()) throw std::runtime_error(result.error()->message);
    return result.slices.at(0).second.at((12 * 32 + 16) * 4 + 3);
  };
  EXPECT_EQ(centreAlpha({0, 0, 0}), 255);
  EXPECT_EQ(centreAlpha({0, 0, 12}), 0);
}

TEST_F(Messages, StatsCountServedAndErrors) {
  const auto before = as<protocol::StatsReply>(client.call("s1", protocol::StatsRequest{}));
  client.call("bad", protocol::UnloadSceneRequest{"nope"});
  const auto after = as<protocol::StatsReply>(client.call("s2", protocol::StatsRequest{}));
  EXPECT_EQ(after.queueDepth, 0u);
  EXPECT_EQ(after.active, 0u);
  EXPECT_EQ(after.scenes, 1u);
  // The first stats reply and the failed unload; a reply counts once it is sent.
  EXPECT_EQ(after.served - before.served, 2u);
  EXPECT_EQ(after.errors - before.errors, 1u);
  EXPECT_GE(after.uptimeS, before.uptimeS);
}

TEST_F(Messages, CancelOfUnknownTargetIsNotFound) {
  EXPECT_EQ(errorOf(client.call("c", protocol::CancelRequest{"never-sent"})).code,
            ErrorCode::NotFound);
}

}  // namespace
}  // namespace epivol::e2e
