// The epipolar pipelines against the brute-force reference on llvmpipe: projection, source-view
// exactness, and the hard cases of issue 3. Each bound says why it is what it is; the figures
// they were set against are in the comments (measured on llvmpipe, Mesa 22.3).
#include <gtest/gtest.h>

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

#include "Evaluation.h"
#include "epivol/ImageIO.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

struct Comparison {
  bench::QualityReport quality;
  FrameStats stats;
};

// Renders `pipeline` and the deferred reference on the same rail and compares every view.
Comparison compare(Renderer::SceneId id, const CameraRail& rail, Pipeline pipeline, int w, int h,
                   bool specular = false, Coverage coverage = Coverage::Auto) {
  RenderOptions opt;
  opt.width = w;
  opt.height = h;
  opt.specular = specular;
  opt.coverage = coverage;
  opt.pipeline = pipeline;
  Comparison c;
  c.stats = renderer().renderFrame(id, rail, opt);
  const auto test = bench::readViews8(renderer(), rail.views());
  opt.pipeline = Pipeline::Deferred;
  renderer().renderFrame(id, rail, opt);
  c.quality = bench::evaluate(test, bench::readViews8(renderer(), rail.views()));
  return c;
}

SceneData translated(SceneData s, const glm::dvec3& by) {
  for (auto& inst : s.instances) inst.world = glm::translate(glm::dmat4(1.0), by) * inst.world;
  return s;
}

RailParams atriumRail(int views, double aspect) {
  RailParams p = defaultRailFor(builtinScene("atrium", 0).worldBounds(), views, aspect);
  return p;
}

class EpipolarBoth : public ::testing::TestWithParam<Pipeline> {};

// Interior pixels of a fronto-parallel square are exact; at its silhouette the epipolar quads of
// a lone pixel side reach half a pixel (+ 0.05) beyond the outermost covered pixel centre, so
// pixel centres within 1 px of the true edge may go either way and are left out.
TEST_P(EpipolarBoth, MarkerLandsOnPredictedPixels) {
  for (std::optional<double> focus : {std::optional<double>{}, std::optional<double>{4.0}}) {
    const glm::dvec3 where{0.5, 0.2, 1.0};
    const double half = 0.3;
    SceneData s;
    s.name = "marker";
    s.materials.push_back(test::flatMaterial({1, 1, 1}));
    test::addQuad(s, where, half, half);
    const auto id = renderer().makeResident(s);
    for (int views : {1, 2, 3, 8}) {
      const CameraRail rail(
          test::testRail({0.3, 0.2, 6.0}, {0.3, 0.2, 0.0}, views, 1.2, 64.0 / 48.0, 0.5, 50, focus));
      RenderOptions opt;
      opt.pipeline = GetParam();
      opt.width = 64;
      opt.height = 48;
      renderer().renderFrame(id, rail, opt);
      for (int v = 0; v < views; ++v) {
        const glm::dvec3 lo = rail.projectToPixel(where + glm::dvec3(-half, half, 0), v, 64, 48);
        const glm::dvec3 hi = rail.projectToPixel(where + glm::dvec3(half, -half, 0), v, 64, 48);
        const auto c = test::checkCoverage(renderer().readView(v), lo, hi, 1.0, 0.02);
        EXPECT_GT(c.inside, 10);
        EXPECT_EQ(c.wrong, 0) << "views " << views << " view " << v << " focus " << focus.has_value();
      }
    }
    renderer().release(id);
  }
}

INSTANTIATE_TEST_SUITE_P(Epipolar, EpipolarBoth, ::testing::Values(Pipeline::Center, Pipeline::Dual),
                         [](const auto& info) { return std::string(pipelineName(info.param)); });

// Dual acquisition renders views 0 and N-1 itself; interpolation must return them unchanged
// but for half-float storage and silhouette splats, so >= 40 dB (the bound), at half
// the default view size (210x280; measured 48 / 47 dB; at 128x96 the atrium's sub-pixel railings
// bring one end to 38 dB). Mean bounds sit under the measured 34.3 dB / 0.980: texture
// resampling between pixel centres is the error interpolation cannot avoid.
TEST(EpipolarQuality, DualSourceViewsAreExactAndMeanIsHigh) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  const CameraRail rail(atriumRail(8, 210.0 / 280.0));
  const auto c = compare(id, rail, Pipeline::Dual, 210, 280);
  EXPECT_GE(c.quality.perView.front().q.psnr_db, 40.0);
  EXPECT_GE(c.quality.perView.back().q.psnr_db, 40.0);
  EXPECT_GE(c.quality.psnr.mean, 32.0);
  EXPECT_GE(c.quality.ssim.mean, 0.95);
  EXPECT_LT(c.quality.holes.max, 0.01);
  EXPECT_GE(c.stats.counters.at("layers"), 2);
  renderer().release(id);
}

// Centre acquisition cannot see what only the end cameras see: it must report holes at the
// borders of the end views (the thesis's missing borders), more than dual does.
TEST(EpipolarQuality, CenterReportsMissingBorders) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(8, 128.0 / 96.0);
  p.baseline *= 3;
  const CameraRail rail(p);
  const auto center = compare(id, rail, Pipeline::Center, 128, 96);
  const auto dual = compare(id, rail, Pipeline::Dual, 128, 96);
  EXPECT_GT(center.quality.perView.front().holeFraction, 0.001);
  EXPECT_GT(center.quality.holes.mean, dual.quality.holes.mean);
  renderer().release(id);
}

// Camera-relative rendering in double: the same scene and rail moved 1e5 units from the origin
// must give the same quality (within 0.5 dB, the bound). In float world coordinates a
// 1e5 offset alone costs 8e-3 units of precision, several pixels here.
TEST(EpipolarHardCases, FarFromOriginKeepsQuality) {
  const SceneData atrium = builtinScene("atrium", 0);
  const glm::dvec3 offset{1e5, -3e4, 1e5};
  const auto near = renderer().makeResident(atrium);
  const auto far = renderer().makeResident(translated(atrium, offset));
  RailParams p = atriumRail(8, 96.0 / 64.0);
  const auto a = compare(near, CameraRail(p), Pipeline::Dual, 96, 64);
  p.center += offset;
  p.target += offset;
  const auto b = compare(far, CameraRail(p), Pipeline::Dual, 96, 64);
  EXPECT_NEAR(a.quality.psnr.mean, b.quality.psnr.mean, 0.5);
  EXPECT_NEAR(a.quality.ssim.mean, b.quality.ssim.mean, 0.01);
  renderer().release(near);
  renderer().release(far);
}

// near/far = 1e-5: reversed-Z float depth and linear epipolar depth keep ordering, so quality
// (mean, and the exact source view) stays within 1 dB of the default near plane's.
TEST(EpipolarHardCases, NearFarRatio1e5) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(8, 96.0 / 64.0);
  const auto a = compare(id, CameraRail(p), Pipeline::Dual, 96, 64);
  p.nearPlane = p.farPlane * 1e-5;
  const auto b = compare(id, CameraRail(p), Pipeline::Dual, 96, 64);
  EXPECT_NEAR(a.quality.psnr.mean, b.quality.psnr.mean, 1.0);
  EXPECT_NEAR(a.quality.perView.front().q.psnr_db, b.quality.perView.front().q.psnr_db, 1.0);
  renderer().release(id);
}

// Disparity under a pixel over the whole rail: every view is (nearly) the centre view, so each
// must match the reference like a source view does (>= 40 dB).
TEST(EpipolarHardCases, TinyBaselineEqualsCentreView) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(8, 96.0 / 64.0);
  p.baseline = 1e-4;
  for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual}) {
    const auto c = compare(id, CameraRail(p), pipe, 96, 64);
    EXPECT_GE(c.quality.psnr.min, 40.0) << pipelineName(pipe);
    EXPECT_EQ(c.stats.counters.at("layers_source0"), 1) << "delta is infinite: one layer";
  }
  renderer().release(id);
}

// Ends barely overlap: no crash, finite numbers, and holes reported rather than hidden.
TEST(EpipolarHardCases, HugeBaselineReportsHoles) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(5, 96.0 / 64.0);
  p.baseline = 2.0 * glm::length(p.target - p.center);
  const auto c = compare(id, CameraRail(p), Pipeline::Center, 96, 64);
  EXPECT_GT(c.quality.holes.max, 0.01);  // measured 3 % in the end views
  EXPECT_TRUE(std::isfinite(c.quality.ssim.mean));
  renderer().release(id);
}

// Odd and tiny sizes and 1, 2, 3 views: every view must render and read back at its size.
TEST(EpipolarHardCases, OddSizesAndFewViews) {
  const auto id = renderer().makeResident(builtinScene("cube", 0));
  for (auto [w, h] : {std::pair{1, 1}, std::pair{333, 77}, std::pair{64, 48}})
    for (int views : {1, 2, 3}) {
      const RailParams p = test::testRail({0.4, 0.6, 4}, {0, 0, 0}, views, 0.5, double(w) / h, 0.5, 20);
      const CameraRail rail(p);
      for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual}) {
        RenderOptions opt;
        opt.pipeline = pipe;
        opt.width = w;
        opt.height = h;
        renderer().renderFrame(id, rail, opt);
        for (int v = 0; v < views; ++v) {
          const ImageF img = renderer().readView(v);
          ASSERT_EQ(img.width, w);
          ASSERT_EQ(img.height, h);
        }
        if (w == 64) {  // the cube covers the centre pixel of every view
          const ImageF img = renderer().readView(views - 1);
          EXPECT_GT(img.pixel(32, 24)[3], 0.5f);
        }
      }
    }
  renderer().release(id);
}

// A curtain 1 % of the distance in front of a wall: the extended depth offset skips wall behind
// the curtain that no camera on the rail can see, so no more active pixels than without it, and
// nothing breaks. The quality bound (27 dB, measured 29.2) is set by silhouettes: at fractional
// disparities each of the 12 curtain edges is off by up to one pixel column (splats cannot know
// where inside a pixel an edge lies), about 6 % of the pixels at this size.
TEST(EpipolarHardCases, CurtainJustInFrontOfWall) {
  SceneData s;
  s.name = "curtain";
  s.materials.push_back(test::flatMaterial({0.7f, 0.7f, 0.6f}));
  s.materials.push_back(test::flatMaterial({0.6f, 0.1f, 0.1f}));
  test::addQuad(s, {0, 0, 0}, 6, 4, 0);  // the wall fills every view
  for (int i = 0; i < 6; ++i) test::addQuad(s, {-2.5 + i, 0, 0.06}, 0.3, 1.5, 1);
  const auto id = renderer().makeResident(s);
  const RailParams p = test::testRail({0, 0, 6}, {0, 0, 0}, 8, 0.6, 96.0 / 64.0, 1, 20);
  RenderOptions opt;
  opt.pipeline = Pipeline::Dual;
  opt.width = 96;
  opt.height = 64;
  const auto with = renderer().renderFrame(id, CameraRail(p), opt);
  opt.depthOffset = false;
  const auto without = renderer().renderFrame(id, CameraRail(p), opt);
  EXPECT_LT(with.counters.at("active_pixels"), without.counters.at("active_pixels"));
  const auto c = compare(id, CameraRail(p), Pipeline::Dual, 128, 96);
  EXPECT_GE(c.quality.psnr.mean, 27.0);
  renderer().release(id);
}

// A wall parallel to the view direction on the centre axis: the centre camera sees it edge-on
// and captures nothing of its faces, so in the end views it shows the wall behind instead; dual
// sees both faces (thesis 3.3.1), so its end views are exact and much better than center's.
TEST(EpipolarHardCases, WallParallelToViewDirection) {
  SceneData s;
  s.name = "fin";
  s.materials.push_back(test::flatMaterial({0.8f, 0.8f, 0.8f}));
  s.materials.push_back(test::flatMaterial({0.2f, 0.5f, 0.9f}));
  test::addQuad(s, {0, 0, -3}, 4, 3, 0);
  test::addBox(s, {0, 0, -1}, {0.001, 1.0, 2.0}, 1);  // a thin fin along the view axis
  const auto id = renderer().makeResident(s);
  const RailParams p = test::testRail({0, 0, 6}, {0, 0, 0}, 8, 2.0, 96.0 / 64.0, 1, 20);
  const auto center = compare(id, CameraRail(p), Pipeline::Center, 96, 64);
  const auto dual = compare(id, CameraRail(p), Pipeline::Dual, 96, 64);
  EXPECT_GE(dual.quality.perView.front().q.psnr_db, 40.0);
  EXPECT_GT(dual.quality.perView.front().q.psnr_db, center.quality.perView.front().q.psnr_db + 6.0)
      << "center " << center.quality.perView.front().q.psnr_db;
  renderer().release(id);
}

// Camera inside geometry (inside a closed box): must not crash; the views show the inside walls.
TEST(EpipolarHardCases, CameraInsideGeometry) {
  SceneData s;
  s.name = "room";
  s.materials.push_back(test::flatMaterial({0.5f, 0.6f, 0.7f}));
  test::addBox(s, {0, 0, 0}, {3, 3, 3}, 0);
  const auto id = renderer().makeResident(s);
  const RailParams p = test::testRail({0, 0, 1}, {0, 0, -1}, 4, 0.5, 1.0, 0.1, 20);
  const auto c = compare(id, CameraRail(p), Pipeline::Dual, 48, 48);
  EXPECT_GE(c.quality.psnr.min, 30.0);
  renderer().release(id);
}

// Thin dense geometry (a comb of 40 sub-pixel strips): no crash; the source views stay exact
// and the strips (3 px apart, a quarter pixel wide, 2 units before the background) make exactly
// two layers with point coverage (>= 38 dB there: sub-pixel strips are where silhouette splats
// cost most), and with coverage extent, auto's choice for it, one more: the strips' swept bands
// (coverage_GLTest.cpp has their middle views), with the source views exact (>= 45 dB).
TEST(EpipolarHardCases, ThinDenseGeometry) {
  const auto id = renderer().makeResident(test::subPixelComb());
  const RailParams p = test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20);
  const auto c = compare(id, CameraRail(p), Pipeline::Dual, 96, 64, false, Coverage::Point);
  EXPECT_GE(c.quality.perView.front().q.psnr_db, 38.0);
  EXPECT_EQ(c.stats.counters.at("layers_source0"), 2);
  EXPECT_EQ(c.stats.counters.at("layers_source1"), 2);
  const auto e = compare(id, CameraRail(p), Pipeline::Dual, 96, 64);
  EXPECT_EQ(e.stats.counters.at("coverage_extent"), 1);
  EXPECT_GE(e.quality.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(e.quality.perView.back().q.psnr_db, 45.0);
  EXPECT_EQ(e.stats.counters.at("layers_source0"), 3);
  EXPECT_EQ(e.stats.counters.at("layers_source1"), 3);
  std::printf("comb, 8 views: middle views point %.2f dB, extent %.2f dB\n", test::middlePsnr(c.quality),
              test::middlePsnr(e.quality));
  renderer().release(id);
}

}  // namespace
