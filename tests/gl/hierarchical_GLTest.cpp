// --pipeline hierarchical on llvmpipe: on thin interleaved occluders (builtin:pickets) it adds
// source views between the ends and is closer to the reference than dual; with a threshold no
// range exceeds it is dual; every chosen source view is exact; the choice is in the report.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Renderer.h"
#include "support/NoGlErrors.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

constexpr int kW = 96, kH = 72, kViews = 16;

struct Frame {
  FrameStats stats;
  std::vector<Image8> views;
};

Frame render(Renderer::SceneId id, const CameraRail& rail, RenderOptions opt) {
  opt.width = kW;
  opt.height = kH;
  Frame f;
  f.stats = renderer().renderFrame(id, rail, opt);
  for (int v = 0; v < rail.views(); ++v) f.views.push_back(toSrgb8(renderer().readView(v)));
  return f;
}

double meanSsim(const Frame& a, const Frame& ref) {
  double s = 0;
  for (size_t v = 0; v < a.views.size(); ++v) s += ssim(a.views[v], ref.views[v]);
  return s / static_cast<double>(a.views.size());
}

std::vector<int> chosenViews(const FrameStats& s) {
  std::vector<int> views;
  for (int i = 0;; ++i) {
    auto it = s.counters.find("hierarchy_source" + std::to_string(i) + "_view");
    if (it == s.counters.end()) break;
    views.push_back(static_cast<int>(it->second));
  }
  return views;
}

class Hierarchical : public ::testing::Test {
 protected:
  void SetUp() override {
    const SceneData scene = builtinScene("pickets", 0);
    id = renderer().makeResident(scene);
    rail.emplace(defaultRailFor(scene.worldBounds(), kViews, static_cast<double>(kW) / kH, scene.viewHint));
  }
  void TearDown() override { renderer().release(id); }
  Renderer::SceneId id = 0;
  std::optional<CameraRail> rail;
};

TEST_F(Hierarchical, MoreSourcesOnThinOccludersAndCloserToTheReference) {
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  const Frame reference = render(id, *rail, ref);
  RenderOptions dual;
  dual.pipeline = Pipeline::Dual;
  const Frame d = render(id, *rail, dual);
  RenderOptions hier;
  hier.pipeline = Pipeline::Hierarchical;
  const Frame h = render(id, *rail, hier);
  const std::vector<int> chosen = chosenViews(h.stats);
  ASSERT_GT(chosen.size(), 2u) << "no source view added between the ends";
  EXPECT_LE(static_cast<int>(chosen.size()), hier.maxSourceViews);
  EXPECT_EQ(chosen.front(), 0);
  EXPECT_EQ(chosen.back(), kViews - 1);
  EXPECT_EQ(h.stats.counters.at("source_views"), static_cast<double>(chosen.size()));
  // Each added view says what the heuristic predicted for the range it split (above threshold).
  for (size_t i = 1; i + 1 < chosen.size(); ++i)
    EXPECT_GT(h.stats.counters.at("hierarchy_source" + std::to_string(i) + "_holes_percent"), hier.holeThreshold);
  // Source views are rendered, not interpolated: exact.
  for (int v : chosen) EXPECT_GE(psnr(h.views[static_cast<size_t>(v)], reference.views[static_cast<size_t>(v)]), 45.0) << "view " << v;
  const double sh = meanSsim(h, reference), sd = meanSsim(d, reference);
  std::printf("mean SSIM: hierarchical %.4f with %zu sources, dual %.4f\n", sh, chosen.size(), sd);
  EXPECT_GT(sh, sd + 0.005);
}

// With the same coverage (auto takes the extent for hierarchical, not for dual on this scene).
TEST_F(Hierarchical, AThresholdNoRangeExceedsIsDual) {
  for (Coverage coverage : {Coverage::Point, Coverage::Extent}) {
    RenderOptions dual;
    dual.pipeline = Pipeline::Dual;
    dual.coverage = coverage;
    const Frame d = render(id, *rail, dual);
    RenderOptions hier;
    hier.pipeline = Pipeline::Hierarchical;
    hier.holeThreshold = 100;
    hier.coverage = coverage;
    const Frame h = render(id, *rail, hier);
    EXPECT_EQ(chosenViews(h.stats), (std::vector<int>{0, kViews - 1}));
    for (int v = 0; v < kViews; ++v)
      EXPECT_TRUE(std::isinf(psnr(h.views[static_cast<size_t>(v)], d.views[static_cast<size_t>(v)])))
          << coverageName(coverage) << " coverage, view " << v;
  }
}

TEST_F(Hierarchical, BudgetAndInterpolatorAreChecked) {
  RenderOptions hier;
  hier.pipeline = Pipeline::Hierarchical;
  hier.holeThreshold = 0;
  hier.maxSourceViews = 3;
  const Frame h = render(id, *rail, hier);
  EXPECT_EQ(chosenViews(h.stats).size(), 3u);
  EXPECT_EQ(h.stats.counters.at("hierarchy_budget_stopped"), 1.0);
  hier.interpolator = Interpolator::Geometry;
  hier.width = kW;
  hier.height = kH;
  EXPECT_THROW(renderer().renderFrame(id, *rail, hier), Error);
  hier.interpolator = Interpolator::Compute;
  hier.maxSourceViews = 1;
  EXPECT_THROW(renderer().renderFrame(id, *rail, hier), Error);
}

}  // namespace
