// Readback in bounded pieces: a quilt assembled view by view (what a quilt too large for one
// draw and one transfer gets, e.g. 8 views of 4096 x 4096) equals the one-pass quilt texel for
// texel, and the cost model refuses what the context cannot hold, naming the limit.
#include <gtest/gtest.h>

#include "epivol/Error.h"
#include "epivol/Quilt.h"
#include "epivol/Renderer.h"
#include "epivol/Scene.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

RailParams smallRail(int views) {
  return test::testRail({0.3, 0.2, 6.0}, {0.3, 0.2, 0.0}, views, 1.2, 64.0 / 48.0, 0.5, 50,
                        std::nullopt);
}

// 7 views in a 4 x 2 grid: one empty tile, which both paths must leave transparent black.
ImageF quiltWith(std::uint64_t pieceBytes, Pipeline pipeline, const QuiltLayout& layout) {
  Renderer renderer(Renderer::Options{.debugOutput = true, .readbackPieceBytes = pieceBytes});
  const auto scene = renderer.makeResident(builtinScene("cube", 0));
  RenderOptions options;
  options.pipeline = pipeline;
  options.width = 64;
  options.height = 48;
  options.depth = true;
  renderer.renderFrame(scene, CameraRail(smallRail(7)), options);
  return renderer.readQuilt(layout);
}

class Readback : public ::testing::TestWithParam<Pipeline> {};

TEST_P(Readback, QuiltViewByViewEqualsOnePass) {
  const QuiltLayout layout = makeQuiltLayout(7, 64, 48, {4, 2});
  // 256 x 96 x 20 bytes is about 480 KiB: one pass with the default 64 MiB pieces; with 1 KiB
  // pieces (one row per transfer) it is assembled view by view.
  const ImageF onePass = quiltWith(kDefaultReadbackPieceBytes, GetParam(), layout);
  const ImageF pieces = quiltWith(1024, GetParam(), layout);
  ASSERT_EQ(onePass.rgba.size(), pieces.rgba.size());
  ASSERT_EQ(onePass.depth.size(), pieces.depth.size());
  std::size_t covered = 0;
  for (std::size_t i = 0; i < onePass.rgba.size(); ++i) {
    ASSERT_EQ(onePass.rgba[i], pieces.rgba[i]) << "float " << i;  // same texels, no filtering
    covered += onePass.rgba[i] != 0.0f;
  }
  for (std::size_t i = 0; i < onePass.depth.size(); ++i)
    ASSERT_EQ(onePass.depth[i], pieces.depth[i]) << "depth " << i;
  EXPECT_GT(covered, 1000u) << "the cube must be visible, or the comparison proves nothing";
  // The empty tile (view 7: column 3 of the top row, i.e. the first tile row in memory).
  for (int y = 0; y < 48; ++y)
    for (int x = 3 * 64; x < 4 * 64; ++x)
      ASSERT_EQ(pieces.rgba[(static_cast<std::size_t>(y) * layout.width + x) * 4 + 3], 0.0f);
}

INSTANTIATE_TEST_SUITE_P(Pipelines, Readback,
                         ::testing::Values(Pipeline::Multiview, Pipeline::Center));

// What llvmpipe reports: 16384 texels, 2048 layers. The model refuses before allocating.
TEST(ReadbackLimits, OversizeFramesAreTooLargeAndNameTheLimit) {
  const RenderLimits limits{16384, 2048, 2048};
  auto kindOf = [&](RenderOptions options, int views) {
    try {
      estimateFrame(limits, options, views);
    } catch (const Error& e) {
      return std::make_pair(e.kind(), std::string(e.what()));
    }
    return std::make_pair(ErrorKind::Failure, std::string("accepted"));
  };
  RenderOptions wide;
  wide.width = 16777216;
  wide.height = 1;
  auto [kind, message] = kindOf(wide, 1);
  EXPECT_EQ(kind, ErrorKind::TooLarge);
  EXPECT_NE(message.find("GL_MAX_TEXTURE_SIZE"), std::string::npos) << message;
  RenderOptions dual;
  dual.pipeline = Pipeline::Dual;
  dual.width = dual.height = 4096;
  std::tie(kind, message) = kindOf(dual, 8);
  EXPECT_EQ(kind, ErrorKind::TooLarge);
  EXPECT_NE(message.find("GL_MAX_ARRAY_TEXTURE_LAYERS"), std::string::npos) << message;
  RenderOptions zero;
  zero.width = 0;
  std::tie(kind, message) = kindOf(zero, 1);
  EXPECT_EQ(kind, ErrorKind::BadInput);
  // 8 views of 4096 x 4096: allowed, 1 GiB of volume and a 2 GiB float quilt read view by view.
  RenderOptions big;
  big.pipeline = Pipeline::Multiview;
  big.width = big.height = 4096;
  const QuiltLayout quilt = makeQuiltLayout(8, 4096, 4096, defaultQuiltGrid(8));
  const FrameCost cost = estimateFrame(limits, big, 8, quilt);
  EXPECT_EQ(cost.volumeBytes, 1ull << 30);
  EXPECT_EQ(cost.hostBytes, 2ull << 30);
  EXPECT_LT(cost.gpuBytes, 2ull << 30) << "no quilt-sized target: it is assembled view by view";
}

}  // namespace
