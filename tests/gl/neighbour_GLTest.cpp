// Dual's sources asking each other's layers (single-pass acquisition keeps both, the compute
// interpolator's OTHER_DEPTH): each source adds to the other's views only what the other's
// layers do not hold, where estimating it from its own layer flags nearly every quad.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "Evaluation.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

RenderOptions dual(int w, int h, bool ask) {
  RenderOptions o;
  o.pipeline = Pipeline::Dual;
  o.width = w;
  o.height = h;
  o.acquisition = Acquisition::SinglePass;
  o.askNeighbour = ask;
  return o;
}

double counter(const FrameStats& s, const char* name) {
  const auto it = s.counters.find(name);
  return it == s.counters.end() ? -1.0 : it->second;
}

struct Asked {
  test::Frame8 asked, estimated;
  bench::QualityReport qa, qe;  // against deferred
};

Asked askedAndEstimated(Renderer::SceneId id, const CameraRail& rail, int w, int h) {
  RenderOptions ref = dual(w, h, true);
  ref.pipeline = Pipeline::Deferred;
  const auto reference = test::renderViews8(id, rail, ref);
  Asked r;
  r.asked = test::renderViews8(id, rail, dual(w, h, true));
  r.estimated = test::renderViews8(id, rail, dual(w, h, false));
  test::expectNoGlError();
  r.qa = bench::evaluate(r.asked.views, reference.views);
  r.qe = bench::evaluate(r.estimated.views, reference.views);
  return r;
}

// The atrium as `epivol render` frames it, 16 views of 128x96: asking adds fewer quads to the
// other source's views than estimating (measured 6623 against 9521 of 11710 here, where much of
// the small image lies outside the other frustum; 40 % against 91 % of the quads on the main
// job), at the same error: the middle views within 0.05 dB, no view more than 0.3 dB worse, no
// more holes, and the source views exact.
TEST(Dual, AskingTheNeighbourAddsLessAtEqualError) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  const CameraRail rail = test::framedRail(atrium, 16);
  const Asked r = askedAndEstimated(id, rail, 128, 96);
  const FrameStats& a = r.asked.stats;
  const FrameStats& e = r.estimated.stats;
  std::printf("atrium: lacking quads %.0f asked, %.0f estimated, of %.0f; %.3f vs %.3f dB, holes %.5f vs %.5f\n",
              counter(a, "epipolar_lacking_quads"), counter(e, "epipolar_lacking_quads"),
              counter(a, "epipolar_quads"), test::middlePsnr(r.qa), test::middlePsnr(r.qe), r.qa.holes.mean,
              r.qe.holes.mean);
  EXPECT_EQ(counter(a, "epipolar_held_asked"), 1);
  EXPECT_EQ(counter(e, "epipolar_held_asked"), 0);
  EXPECT_EQ(counter(a, "epipolar_quads"), counter(e, "epipolar_quads"));
  EXPECT_LT(counter(a, "epipolar_lacking_quads"), 0.8 * counter(e, "epipolar_lacking_quads"));
  EXPECT_GE(test::middlePsnr(r.qa), test::middlePsnr(r.qe) - 0.05);
  for (size_t v = 0; v < r.qa.perView.size(); ++v)
    EXPECT_GE(r.qa.perView[v].q.psnr_db, r.qe.perView[v].q.psnr_db - 0.3) << "view " << v;
  EXPECT_LE(r.qa.holes.mean, r.qe.holes.mean + 1e-5);
  EXPECT_GE(r.qa.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(r.qa.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// Asking needs both sources' layers at once. Here the second source sees a stack of six cards
// that lie outside the first source's frustum, so its layers outgrow the arrays the first
// source's fitted in (a fresh process starts them at four layers) and they are reallocated
// while the first source's are still to be interpolated: those must be copied across, or the
// first source's views come out empty or wrong.
TEST(Dual, FirstSourcesLayersSurviveTheSecondSourcesGrowing) {
  CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 2.0, 64.0 / 48.0, 0.5, 30));
  const double side = rail.offset(rail.views() - 1) > 0 ? 1.0 : -1.0;  // the second source's
  const double b = rail.offset(rail.views() - 1), p00 = rail.p00();
  SceneData s;
  s.name = "one-sided stack";
  s.materials.push_back(test::flatMaterial({0.7f, 0.7f, 0.7f}));
  s.materials.push_back(test::flatMaterial({0.9f, 0.4f, 0.2f}));
  test::addQuad(s, {0, 0, -2}, 12, 8, 0);  // the wall both sources see
  for (int i = 0; i < 6; ++i) {
    // Along the second source's ray at NDC x = 0.8 (towards its side), 0.35 apart in depth.
    const double d = 3.5 + 0.35 * i;
    test::addQuad(s, {b + side * 0.8 * d / p00, 0, 6 - d}, 0.3, 0.5, 1);
  }
  const auto id = renderer().makeResident(s);
  const Asked r = askedAndEstimated(id, rail, 64, 48);
  const FrameStats& a = r.asked.stats;
  std::printf("stack: layers %.0f / %.0f, layer regrows %.0f; %.3f vs %.3f dB\n", counter(a, "layers_source0"),
              counter(a, "layers_source1"), counter(a, "acquisition_layer_regrows"), test::middlePsnr(r.qa),
              test::middlePsnr(r.qe));
  EXPECT_EQ(counter(a, "epipolar_held_asked"), 1);
  EXPECT_LE(counter(a, "layers_source0"), 2);
  EXPECT_GE(counter(a, "layers_source1"), 6);
  EXPECT_GE(counter(a, "acquisition_layer_regrows"), 1);
  EXPECT_GE(test::middlePsnr(r.qa), test::middlePsnr(r.qe) - 0.05);
  EXPECT_GE(r.qa.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(r.qa.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// A scene both sources see as one surface (the cube: one layer each) is peeled from the second
// frame on (auto acquisition, layer reduction's plan). Both first layers are then peeled before
// either is interpolated, so the sources ask each other as with single pass: frame 1 (no plan
// yet, peeled and interpolated source by source) flagged every quad lacking (estimated), frame 2
// only those the other does not hold, and its views are single pass's to the bit (the two
// acquisitions give the same layers).
TEST(Dual, PeelingOneLayerASourceAsksTheNeighbour) {
  const SceneData cube = builtinScene("cube", 0);
  const auto id = renderer().makeResident(cube);
  const CameraRail rail = test::framedRail(cube, 12);
  RenderOptions peel = dual(96, 64, true);
  peel.acquisition = Acquisition::Peel;
  const test::Frame first = test::renderViews(id, rail, peel);
  const test::Frame second = test::renderViews(id, rail, peel);
  const test::Frame single = test::renderViews(id, rail, dual(96, 64, true));
  test::expectNoGlError();
  std::printf("cube: lacking quads %.0f estimated, %.0f asked (single pass %.0f) of %.0f\n",
              counter(first.stats, "epipolar_lacking_quads"), counter(second.stats, "epipolar_lacking_quads"),
              counter(single.stats, "epipolar_lacking_quads"), counter(second.stats, "epipolar_quads"));
  EXPECT_EQ(counter(first.stats, "layer_reduction"), 0);
  EXPECT_EQ(counter(first.stats, "epipolar_held_asked"), 0);
  EXPECT_EQ(counter(second.stats, "layer_reduction"), 1);
  EXPECT_EQ(counter(second.stats, "layers"), 2);
  EXPECT_EQ(counter(second.stats, "epipolar_held_asked"), 1);
  EXPECT_EQ(counter(second.stats, "epipolar_lacking_quads"), counter(single.stats, "epipolar_lacking_quads"));
  // Measured: 176 of 440 quads lacking asked, 352 estimated.
  EXPECT_LT(counter(second.stats, "epipolar_lacking_quads"), 0.75 * counter(first.stats, "epipolar_lacking_quads"));
  const test::Difference d = test::difference(second, single);
  EXPECT_EQ(d.pixels, 0) << "largest difference " << d.maxAbs;
  // The frame after keeps asking (the slots are peeled again, not left from the last frame).
  const test::Frame third = test::renderViews(id, rail, peel);
  EXPECT_EQ(counter(third.stats, "epipolar_held_asked"), 1);
  EXPECT_EQ(test::difference(third, second).pixels, 0);
  renderer().release(id);
}

// The daemon admits a frame by estimateFrame's GPU bytes. With both sources' layers resident
// that estimate must still cover what the frame allocates (scene apart): the atrium has four
// layers a source, the first frame's node buffer is four nodes a pixel. The estimate used to
// count two peeling layers, under half of dual's single-pass layers here.
TEST(Dual, TheFrameEstimateCoversBothSourcesLayers) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  const CameraRail rail = test::framedRail(atrium, 16);
  for (Pipeline pipe : {Pipeline::Dual, Pipeline::Center})
    for (Acquisition acq : {Acquisition::SinglePass, Acquisition::Peel}) {
      RenderOptions o = dual(128, 96, true);
      o.pipeline = pipe;
      o.acquisition = acq;
      const FrameStats stats = renderer().renderFrame(id, rail, o);
      const std::uint64_t used = stats.memoryBytes.at("total") - stats.memoryBytes.at("scene");
      const std::uint64_t estimate = estimateFrame(renderer().limits(), o, rail.views()).gpuBytes;
      std::printf("%s %s: %llu bytes used, %llu estimated\n", std::string(pipelineName(pipe)).c_str(),
                  acq == Acquisition::Peel ? "peel" : "single pass", static_cast<unsigned long long>(used),
                  static_cast<unsigned long long>(estimate));
      EXPECT_LE(used, estimate) << pipelineName(pipe);
      EXPECT_LE(estimate, 3 * used) << pipelineName(pipe) << ": the estimate should stay near the frame";
    }
  renderer().release(id);
}

}  // namespace
