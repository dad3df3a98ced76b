// The renderer's options and the device presets on the wire (protocol/README.md, render): each
// field reaches the renderer, shown by what it changes in the replies of the real daemon.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "DaemonFixture.h"
#include "epivol/ImageIO.h"
#include "epivol/QuiltMetadata.h"

namespace epivol::e2e {
namespace {

using protocol::ImageFormat;
using protocol::OutputKind;

class Settings : public ::testing::Test {
 protected:
  void SetUp() override {
    as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  }

  RenderResult render(const protocol::RenderRequest& request) {
    const std::string id = "r" + std::to_string(++next_);
    client.send(id, request);
    RenderResult result = collectRender(client, id);
    if (result.error()) ADD_FAILURE() << result.error()->message;
    return result;
  }

  // A request the daemon must refuse as BAD_REQUEST before `accepted`, saying `says`.
  void expectRefusedBeforeAccepted(const protocol::RenderRequest& request, const std::string& id,
                                   const std::string& says) {
    client.send(id, request);
    const RenderResult refused = collectRender(client, id);
    ASSERT_NE(refused.error(), nullptr) << id;
    EXPECT_EQ(refused.error()->code, protocol::ErrorCode::BadRequest) << id;
    EXPECT_NE(refused.error()->message.find(says), std::string::npos) << refused.error()->message;
    EXPECT_FALSE(refused.accepted) << id;
  }

  static bool hasStage(const RenderResult& result, const std::string& name) {
    const auto& stages = as<protocol::DoneReply>(result.final).stagesMs;
    return std::any_of(stages.begin(), stages.end(),
                       [&](const auto& stage) { return stage.first == name; });
  }

  // Bytes of the rgba8 slices that differ between two renders of the same rail.
  static std::size_t differingBytes(const RenderResult& a, const RenderResult& b) {
    std::size_t count = 0;
    EXPECT_EQ(a.slices.size(), b.slices.size());
    for (std::size_t v = 0; v < std::min(a.slices.size(), b.slices.size()); ++v) {
      const auto& pa = a.slices[v].second;
      const auto& pb = b.slices[v].second;
      EXPECT_EQ(pa.size(), pb.size());
      for (std::size_t i = 0; i < std::min(pa.size(), pb.size()); ++i) count += pa[i] != pb[i];
    }
    return count;
  }

  Daemon daemon;
  Client client{daemon.endpoint()};
  int next_ = 0;
};

TEST_F(Settings, ShadingOptionsChangeTheImageOrTheStages) {
  protocol::RenderRequest request = tinyRender("cube", 3);
  request.pipeline = protocol::Pipeline::Deferred;
  const RenderResult plain = render(request);
  EXPECT_FALSE(hasStage(plain, "ssao"));

  request.settings.specular = true;
  const RenderResult specular = render(request);
  // The highlight of one light on the cube's faces: some pixels, not none.
  EXPECT_GT(differingBytes(plain, specular), 0u) << "specular did not reach the renderer";

  request.settings.specular = false;
  request.settings.ssao = true;
  const RenderResult ssao = render(request);
  EXPECT_TRUE(hasStage(ssao, "ssao")) << "ssao did not reach the renderer";
}

TEST_F(Settings, BothInterpolatorsRenderTheSameViews) {
  protocol::RenderRequest request = tinyRender("cube", 5);
  request.rail.baseline = 0.8;
  request.settings.interpolator = protocol::Interpolator::Compute;
  const RenderResult compute = render(request);
  request.settings.interpolator = protocol::Interpolator::Geometry;
  const RenderResult geometry = render(request);
  // Only the geometry path captures active pixels into a buffer first (GeometryInterpolator.h).
  EXPECT_FALSE(hasStage(compute, "capture"));
  EXPECT_TRUE(hasStage(geometry, "capture")) << "interpolator did not reach the renderer";
  // The two fill the same volume: at most a few edge pixels of 5 x 32 x 24 differ (rasterized
  // quads against resolved spans round coverage differently at a span's end).
  ASSERT_EQ(compute.slices.size(), 5u);
  ASSERT_EQ(geometry.slices.size(), 5u);
  EXPECT_LT(differingBytes(compute, geometry), 5u * 32 * 24 * 4 / 20);

  request.settings.acquisition = protocol::Acquisition::SinglePass;
  const RenderResult singlePass = render(request);
  EXPECT_EQ(singlePass.slices.size(), 5u);
}

TEST_F(Settings, ResolveShadingRunsItsPassOrIsRefusedBeforeAccepted) {
  protocol::RenderRequest request = tinyRender("cube", 4);
  request.settings.shading = protocol::Shading::Resolve;
  const RenderResult resolved = render(request);
  EXPECT_TRUE(hasStage(resolved, "resolve")) << "shading did not reach the renderer";
  EXPECT_EQ(resolved.slices.size(), 4u);

  request.settings.specular = true;  // resolve has no specular term: the client's mistake
  expectRefusedBeforeAccepted(request, "resolve-specular", "specular");
}

// spec_mode and spec_splits reach the renderer (piecewise changes the highlight's pixels, and a
// changed split count is a new frame, not a reused one), and piecewise with the geometry
// interpolator is refused before accepted.
TEST_F(Settings, PiecewiseSpecularReachesTheRendererOrIsRefusedBeforeAccepted) {
  protocol::RenderRequest request = tinyRender("cube", 9);
  request.rail.baseline = 0.8;
  request.settings.specular = true;
  const RenderResult fragment = render(request);
  request.settings.specMode = protocol::SpecMode::Piecewise;
  request.settings.specSplits = 1;
  const RenderResult one = render(request);
  request.settings.specSplits = 8;
  const RenderResult eight = render(request);
  EXPECT_GT(differingBytes(fragment, one), 0u) << "spec_mode did not reach the renderer";
  EXPECT_GT(differingBytes(one, eight), 0u) << "spec_splits did not reach the renderer";

  request.settings.interpolator = protocol::Interpolator::Geometry;
  expectRefusedBeforeAccepted(request, "piecewise-geometry", "compute interpolator");
}

// coverage reaches the renderer: extent with the geometry interpolator is refused before
// accepted, naming the flag, and with the compute interpolator it renders.
TEST_F(Settings, CoverageExtentIsRefusedWithTheGeometryInterpolatorBeforeAccepted) {
  protocol::RenderRequest request = tinyRender("cube");
  request.settings.coverage = protocol::Coverage::Extent;
  EXPECT_EQ(render(request).slices.size(), 4u);
  request.settings.interpolator = protocol::Interpolator::Geometry;
  expectRefusedBeforeAccepted(request, "extent-geometry", "--coverage extent");
}

TEST_F(Settings, MaxLayersLimitsWhatTheEndViewsSee) {
  // A convex cube has one layer from any camera; the atrium's columns hide the walls behind them
  // from the centre camera, and only later layers fill them in the end views.
  as<protocol::SceneLoadedReply>(client.call("atrium", builtinLoad("atrium", "atrium", 0)));
  protocol::RenderRequest request = tinyRender("atrium", 5);
  request.width = 64;
  request.height = 48;
  request.settings.layerReduction = false;
  const RenderResult all = render(request);
  request.settings.maxLayers = 1;
  const RenderResult oneLayer = render(request);
  EXPECT_GT(differingBytes(all, oneLayer), 0u) << "max_layers did not reach the renderer";
}

TEST_F(Settings, DepthIsAZChannelInExrQuiltsAndSlices) {
  protocol::RenderRequest request = tinyRender("cube", 4, OutputKind::Quilt, ImageFormat::Exr);
  const RenderResult without = render(request);
  ASSERT_TRUE(without.quilt);
  EXPECT_FALSE(decodeExr(without.quilt->second).hasDepth());

  request.settings.depth = true;
  const RenderResult quilt = render(request);
  ASSERT_TRUE(quilt.quilt);
  const ImageF image = decodeExr(quilt.quilt->second);
  ASSERT_TRUE(image.hasDepth()) << "depth did not reach the EXR";
  // The cube covers the centre of every view: some depths finite and inside near..far.
  const auto finite = std::count_if(image.depth.begin(), image.depth.end(),
                                    [](float z) { return std::isfinite(z) && z > 0; });
  EXPECT_GT(finite, 0);
  // Every EXR quilt says its grid in its header, as the quilt reply does.
  const auto metadata = readExrQuiltMetadata(quilt.quilt->second);
  ASSERT_TRUE(metadata);
  EXPECT_EQ(metadata->viewX, quilt.quilt->first.cols);
  EXPECT_EQ(metadata->viewY, quilt.quilt->first.rows);
  EXPECT_EQ(metadata->viewTotal, 4);

  request.output.kind = OutputKind::Slices;
  request.output.grid.reset();
  const RenderResult slices = render(request);
  ASSERT_EQ(slices.slices.size(), 4u);
  EXPECT_TRUE(decodeExr(slices.slices[0].second).hasDepth());

  request.output.format = ImageFormat::Png;  // no Z channel: refused before accepted
  expectRefusedBeforeAccepted(request, "png-depth", "depth needs output.format exr");
}

TEST_F(Settings, DevicePresetGivesTheDisplaysQuilt) {
  // Portrait's 8x6 grid and 0.75 aspect at a small tile, so the test stays fast.
  protocol::RenderRequest request = tinyRender("cube", 48, OutputKind::Quilt, ImageFormat::Exr);
  request.device = "portrait";
  request.width = 21;
  request.height = 28;
  request.output.grid = protocol::Grid{8, 6};
  const RenderResult result = render(request);
  ASSERT_TRUE(result.quilt);
  const auto& [quilt, payload] = *result.quilt;
  EXPECT_EQ(quilt.cols, 8);
  EXPECT_EQ(quilt.rows, 6);
  EXPECT_DOUBLE_EQ(quilt.aspect, 0.75);
  EXPECT_EQ(quilt.suffix, "_qs8x6a0.75");
  const ImageF image = decodeExr(payload);
  EXPECT_EQ(image.width, 8 * 21);
  EXPECT_EQ(image.height, 6 * 28);

  // Go's aspect (0.5625) is not its tile's: the quilt says the display's.
  request.device = "go";
  request.rail.views = 66;
  request.output.grid = protocol::Grid{11, 6};
  request.width = 12;
  request.height = 22;
  const RenderResult go = render(request);
  ASSERT_TRUE(go.quilt);
  EXPECT_EQ(go.quilt->first.suffix, "_qs11x6a0.5625");
  const auto metadata = readExrQuiltMetadata(go.quilt->second);
  ASSERT_TRUE(metadata);
  EXPECT_EQ(metadata->viewX, 11);
  EXPECT_EQ(metadata->viewY, 6);
  EXPECT_DOUBLE_EQ(metadata->aspect, 0.5625);
}

}  // namespace
}  // namespace epivol::e2e
