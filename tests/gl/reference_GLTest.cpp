// The reference pipelines (deferred, multiview) on llvmpipe: projected positions against the
// rail's closed-form projection, motion parallax, and agreement between the two pipelines.
#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

#include "epivol/Metrics.h"
#include "epivol/ImageIO.h"
#include "epivol/Renderer.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

RailParams smallRail(int views, std::optional<double> focus = std::nullopt) {
  return test::testRail({0.3, 0.2, 6.0}, {0.3, 0.2, 0.0}, views, 1.2, 64.0 / 48.0, 0.5, 50, focus);
}

SceneData markerScene(const glm::dvec3& where, double half) {
  SceneData s;
  s.name = "marker";
  s.materials.push_back(test::flatMaterial({1, 1, 1}));
  test::addQuad(s, where, half, half);
  return s;
}

class ReferencePipelines : public ::testing::TestWithParam<Pipeline> {};

TEST(ReferenceContext, ReportsRenderer) {
  EXPECT_FALSE(renderer().info().renderer.empty());
  EXPECT_TRUE(renderer().info().platform == "device" || renderer().info().platform == "surfaceless");
}

// A fronto-parallel square projects to an axis-aligned rectangle whose corners the rail
// predicts in closed form; every pixel whose centre lies inside must be covered and every pixel
// whose centre lies outside must not. Centres within 0.02 px of an edge are left out: there the
// GPU's fixed-point rasterisation (8 sub-pixel bits on llvmpipe) may decide either way.
void checkMarker(Pipeline pipeline, std::optional<double> focus, const glm::dvec3& where) {
  const double half = 0.2;
  const SceneData scene = markerScene(where, half);
  const auto id = renderer().makeResident(scene);
  for (int views : {1, 2, 5, 8}) {
    const CameraRail rail(smallRail(views, focus));
    RenderOptions opt;
    opt.pipeline = pipeline;
    opt.width = 64;
    opt.height = 48;
    renderer().renderFrame(id, rail, opt);
    for (int v = 0; v < views; ++v) {
      const glm::dvec3 lo = rail.projectToPixel(where + glm::dvec3(-half, half, 0), v, 64, 48);
      const glm::dvec3 hi = rail.projectToPixel(where + glm::dvec3(half, -half, 0), v, 64, 48);
      const auto c = test::checkCoverage(renderer().readView(v), lo, hi, 0.02, 0.02);
      EXPECT_GT(c.inside, 4) << "marker must be visible: views " << views << " view " << v;
      EXPECT_EQ(c.wrong, 0) << "views " << views << " view " << v << " rect x " << lo.x << ".."
                          << hi.x << " y " << lo.y << ".." << hi.y;
    }
  }
  renderer().release(id);
}

TEST_P(ReferencePipelines, KnownPointLandsOnPredictedPixelParallel) {
  checkMarker(GetParam(), std::nullopt, {0.9, 0.5, 1.0});
}

TEST_P(ReferencePipelines, KnownPointLandsOnPredictedPixelOffAxis) {
  checkMarker(GetParam(), 4.0, {-0.4, -0.1, 0.5});
}

// With --focus D, a point at distance D stays on one pixel in every view.
TEST_P(ReferencePipelines, FocusPlaneHasZeroParallax) {
  const glm::dvec3 where{0.6, 0.3, 6.0 - 4.0};
  const SceneData scene = markerScene(where, 0.12);
  const auto id = renderer().makeResident(scene);
  const CameraRail rail(smallRail(8, 4.0));
  RenderOptions opt;
  opt.pipeline = GetParam();
  opt.width = 64;
  opt.height = 48;
  renderer().renderFrame(id, rail, opt);
  const glm::dvec2 first = test::coverageCentroid(renderer().readView(0));
  for (int v = 1; v < 8; ++v) {
    const glm::dvec2 c = test::coverageCentroid(renderer().readView(v));
    EXPECT_NEAR(c.x, first.x, 0.25) << "view " << v;
    EXPECT_NEAR(c.y, first.y, 0.25) << "view " << v;
  }
  renderer().release(id);
}

// Parallax: as the camera moves right (+r), points move left in the image, nearer ones more.
TEST_P(ReferencePipelines, NearerObjectsMoveMoreAndLeftward) {
  SceneData s;
  s.name = "parallax";
  s.materials.push_back(test::flatMaterial({1, 1, 1}));
  test::addQuad(s, {0.3, 0.9, 2.5}, 0.1, 0.1);    // near, top half of the image
  test::addQuad(s, {0.3, -1.5, -6.0}, 0.35, 0.35);  // far, bottom half
  const auto id = renderer().makeResident(s);
  const CameraRail rail(smallRail(8));
  RenderOptions opt;
  opt.pipeline = GetParam();
  opt.width = 64;
  opt.height = 48;
  renderer().renderFrame(id, rail, opt);
  const ImageF a = renderer().readView(0), b = renderer().readView(7);
  const double nearShift = test::coverageCentroid(b, 0, 24).x - test::coverageCentroid(a, 0, 24).x;
  const double farShift = test::coverageCentroid(b, 24, 48).x - test::coverageCentroid(a, 24, 48).x;
  EXPECT_LT(nearShift, 0.0);
  EXPECT_LT(farShift, 0.0);
  EXPECT_GT(std::abs(nearShift), 2.0 * std::abs(farShift));
  // Closed form: shift = -P00 * B * (W/2) / z. Each centroid of covered pixel centres is
  // quantised by up to half a pixel, so their difference may be off by one pixel.
  const double p00 = rail.p00();
  EXPECT_NEAR(nearShift, -p00 * 1.2 * 32.0 / 3.5, 1.0);
  EXPECT_NEAR(farShift, -p00 * 1.2 * 32.0 / 12.0, 1.0);
  renderer().release(id);
}

INSTANTIATE_TEST_SUITE_P(Both, ReferencePipelines,
                         ::testing::Values(Pipeline::Deferred, Pipeline::Multiview),
                         [](const auto& info) { return std::string(pipelineName(info.param)); });

// Deferred and multiview shade with the same code; with SSAO off the only differences are the
// G-buffer's half-float storage of albedo and normals. 40 dB (RMS error under 2.6 of 255) is
// the bound; half floats keep the difference near 1 level, so 40 dB has margin.
TEST(ReferenceAgreement, DeferredMatchesMultiview) {
  SceneData s;
  s.name = "boxes";
  s.materials.push_back(test::flatMaterial({0.8f, 0.3f, 0.2f}));
  s.materials.push_back(test::flatMaterial({0.2f, 0.6f, 0.9f}));
  s.materials[1].doubleSided = false;
  test::addBox(s, {0, 0, 0}, {1.5, 1, 0.5}, 0);
  test::addBox(s, {0.8, 0.4, 1.5}, {0.3, 0.3, 0.3}, 1);
  test::addQuad(s, {0, 0, -2}, 4, 3, 0);
  const auto id = renderer().makeResident(s);
  for (bool specular : {false, true}) {
    const CameraRail rail(smallRail(8, 5.0));
    RenderOptions opt;
    opt.width = 64;
    opt.height = 48;
    opt.specular = specular;
    std::vector<Image8> deferred;
    opt.pipeline = Pipeline::Deferred;
    renderer().renderFrame(id, rail, opt);
    for (int v = 0; v < 8; ++v) deferred.push_back(toSrgb8(renderer().readView(v)));
    opt.pipeline = Pipeline::Multiview;
    renderer().renderFrame(id, rail, opt);
    for (int v = 0; v < 8; ++v) {
      const double p = psnr(toSrgb8(renderer().readView(v)), deferred[v]);
      EXPECT_GE(p, 40.0) << "view " << v << " specular " << specular;
    }
  }
  renderer().release(id);
}

// The fill floor writes one fragment per texel of every view, whatever the size: an occlusion
// query counts them, so F0 times exactly the fill it names. Its wall time is not asserted here:
// under a parallel ctest a 128x128 fill once took longer than a 512x512 one (fixed costs and
// scheduling), so the time belongs to `bench`, which records F0 beside every frame.
TEST(FillFloor, FillsEveryTexelOfEveryView) {
  for (const auto [w, h, n] : {std::tuple{128, 128, 8}, std::tuple{512, 512, 8}, std::tuple{64, 48, 3}}) {
    const Renderer::FillFloor f = renderer().measureFillFloor(w, h, n, 2);
    EXPECT_EQ(f.fragments, static_cast<std::uint64_t>(w) * h * n) << w << "x" << h << "x" << n;
    EXPECT_GT(f.ms, 0.0);
    EXPECT_TRUE(std::isfinite(f.ms));
  }
}

}  // namespace
