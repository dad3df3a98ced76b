// Hierarchical acquisition's heuristics and source choice (renderer/src/epipolar/
// HierarchicalSources.h) on depth maps ray-cast here, where the true disocclusions are known.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "epipolar/HierarchicalSources.h"

using namespace epivol;

namespace {

constexpr int kW = 200, kH = 4;
constexpr double kK = 100.0;  // (W / 2) P00: pixels per unit of b / z

// A wall at depth kFar and, optionally, a strip at depth kNear spanning world x in [x0, x1], seen
// by a camera at offset b on a parallel rail: column p looks at world x = (p + 0.5 - W/2) z / k + b.
constexpr double kFar = 10.0, kNear = 4.0;

struct World {
  std::vector<std::pair<double, double>> strips;  // [x0, x1) at depth kNear
  World() { strips.emplace_back(-0.3, 0.3); }
  // A comb: `n` strips `width` wide every `pitch`, centred on 0.
  static World comb(int n, double width, double pitch) {
    World w;
    w.strips.clear();
    for (int i = 0; i < n; ++i) {
      const double c = (i - 0.5 * (n - 1)) * pitch;
      w.strips.push_back({c - width / 2, c + width / 2});
    }
    return w;
  }
  // Depth seen through pixel column p from offset b.
  float depthAt(int p, double b) const {
    const double atNear = (p + 0.5 - kW / 2.0) * kNear / kK + b;
    for (const auto& [x0, x1] : strips)
      if (atNear >= x0 && atNear < x1) return static_cast<float>(kNear);
    return static_cast<float>(kFar);
  }
  SourceDepth view(double b) const {
    SourceDepth d{kW, kH, std::vector<float>(static_cast<std::size_t>(kW) * kH)};
    for (int y = 0; y < kH; ++y)
      for (int p = 0; p < kW; ++p) d.depth[static_cast<std::size_t>(y) * kW + p] = depthAt(p, b);
    return d;
  }
  // Wall pixels of the view at bMid that neither end sees: the true holes, per cent of the view.
  double trueHolesPercent(double bLeft, double bRight, double bMid) const {
    int holes = 0;
    for (int p = 0; p < kW; ++p) {
      if (depthAt(p, bMid) != kFar) continue;
      const double x = (p + 0.5 - kW / 2.0) * kFar / kK + bMid;  // the wall point
      auto seenFrom = [&](double b) {
        // The column that looks at x on the wall from b, and whether the strip is in the way.
        const double col = (x - b) * kK / kFar + kW / 2.0 - 0.5;
        const int c = static_cast<int>(std::lround(col));
        return c < 0 || c >= kW || depthAt(c, b) == kFar;
      };
      if (!seenFrom(bLeft) && !seenFrom(bRight)) ++holes;
    }
    return 100.0 * holes / kW;  // the same in every row
  }
};

const RailDisparity kRail{kK, 0.0};

TEST(HierarchicalHeuristics, AFlatWallHasNoHoles) {
  World w;
  w.strips.clear();
  EXPECT_EQ(reprojectionHolesPercent(w.view(-1), -1, w.view(1), 1, 0, kRail), 0.0);
  EXPECT_EQ(erosionHolesPercent(w.view(-1), -1, w.view(1), 1, kRail), 0.0);
}

// One occluder hides from the middle camera everything it hides from both ends (the shadows are
// convex), so holes need two: a comb of strips in front of the wall, where the middle camera sees
// wall through a gap that one strip hides from the left end and another from the right. The ray
// caster knows those pixels; the estimate must agree to within two pixels of the view.
TEST(HierarchicalHeuristics, ReprojectionCountsTheTrueDisocclusion) {
  World single;
  EXPECT_EQ(single.trueHolesPercent(-1, 1, 0), 0.0);
  EXPECT_EQ(reprojectionHolesPercent(single.view(-1), -1, single.view(1), 1, 0.0, kRail), 0.0);
  int withHoles = 0;
  for (double pitch : {0.4, 0.6, 1.0}) {
    const World w = World::comb(5, 0.15, pitch);
    for (double half : {0.25, 0.5, 1.0}) {
      const double truth = w.trueHolesPercent(-half, half, 0.0);
      const double estimate = reprojectionHolesPercent(w.view(-half), -half, w.view(half), half, 0.0, kRail);
      EXPECT_NEAR(estimate, truth, 2 * 100.0 / kW) << "pitch " << pitch << ", rail +-" << half;
      withHoles += truth > 2 * 100.0 / kW ? 1 : 0;
    }
  }
  EXPECT_GE(withHoles, 3) << "the cases must include real disocclusions";
}

// Erosion is conservative: wherever the reprojection finds holes it finds at least as many
// pixels near edges, and it grows with the rail.
TEST(HierarchicalHeuristics, ErosionIsConservativeAndGrowsWithTheRail) {
  const World w = World::comb(5, 0.15, 0.6);
  double last = 0;
  for (double half : {0.1, 0.3, 0.6, 1.2}) {
    const double eroded = erosionHolesPercent(w.view(-half), -half, w.view(half), half, kRail);
    const double reprojected = reprojectionHolesPercent(w.view(-half), -half, w.view(half), half, 0.0, kRail);
    EXPECT_GE(eroded, reprojected) << half;
    EXPECT_GT(eroded, last) << half;
    last = eroded;
  }
}

struct FakeRail {
  int views = 17;
  double offset(int v) const { return -1.0 + 2.0 * v / (views - 1); }
};

TEST(HierarchicalChoice, SplitsWhileHolesExceedTheThresholdWithinTheBudget) {
  const World w = World::comb(9, 0.15, 0.4);  // the ends (offsets -1, +1) miss 12 % of it
  ASSERT_GT(w.trueHolesPercent(-1, 1, 0), 0.0);
  const FakeRail rail;
  std::map<int, int> rendered;
  auto render = [&](int view, double& ms) {
    ++rendered[view];
    ms = 1.0;
    return w.view(rail.offset(view));
  };
  auto offset = [&](int v) { return rail.offset(v); };
  // Threshold 100 %: the ends only, the first range accepted with its estimate.
  HierarchyResult ends = chooseHierarchicalSources(rail.views, 6, 100.0, HoleHeuristic::Reprojection, offset, kRail, render);
  ASSERT_EQ(ends.chosen.size(), 2u);
  EXPECT_EQ(ends.chosen[0].view, 0);
  EXPECT_EQ(ends.chosen[1].view, 16);
  ASSERT_EQ(ends.accepted.size(), 1u);
  EXPECT_GT(ends.accepted[0].holesPercent, 0.0);
  EXPECT_FALSE(ends.budgetStopped);

  // A threshold below any estimate: every range splits until the budget of 5 views: the ends,
  // 8, then 4 and 12 (breadth first), each rendered once.
  rendered.clear();
  HierarchyResult all = chooseHierarchicalSources(rail.views, 5, -1.0, HoleHeuristic::Reprojection, offset, kRail, render);
  std::vector<int> views;
  for (const auto& c : all.chosen) views.push_back(c.view);
  EXPECT_EQ(views, (std::vector<int>{0, 4, 8, 12, 16}));
  EXPECT_TRUE(all.budgetStopped);
  for (const auto& [view, count] : rendered) EXPECT_EQ(count, 1) << view;
  // Each split source says which range it split and what was predicted there.
  for (const auto& c : all.chosen) {
    if (c.view == 0 || c.view == 16) continue;
    EXPECT_GE(c.holesPercent, 0.0);
    EXPECT_EQ(c.view, (c.rangeFirst + c.rangeLast) / 2);
  }
}

}  // namespace
