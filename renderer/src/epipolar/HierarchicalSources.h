#pragma once
// Hierarchical view acquisition (thesis 3.3.1, "Hierarchical view acquisition", code listings
// 3.4-3.6): the two end views of the rail first, then the midpoint of a range of views while a
// heuristic predicts that the range's two source views miss too much of what the views between
// them see, bounded by a budget of source views. The heuristics work on the source views' first
// depth layers alone, on the CPU (no GL here): a view of W x H depths, rows as GL stores them.
//
// Disparity along the rail: a point at depth z in the view at offset b_a lands in the view at
// b_v at column x + k (b_a - b_v) (1/z - 1/D), k = (W / 2) P00 (shaders/epipolar.glsl).
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

namespace epivol {

enum class HoleHeuristic {
  Erosion,       // thesis listing 3.5: depth edges swept over the range (conservative)
  Reprojection,  // thesis, "a second heuristic": both sources reprojected into the middle view
};

struct SourceDepth {
  int width = 0, height = 0;
  std::vector<float> depth;  // linear view depth, 0 = empty
  float at(int x, int y) const { return depth[static_cast<std::size_t>(y) * width + x]; }
};

struct RailDisparity {
  double k = 0;         // (W / 2) P00: pixels per unit of b (1/z - 1/D)
  double invFocus = 0;  // 1 / D, 0 for a parallel rail
  double shift(double from, double to, float z) const { return k * (from - to) * (1.0 / z - invFocus); }
};

// Erosion (thesis listing 3.5, with its text's reading of the test; DESIGN.md notes the inverted
// `if`): per row, a depth edge map (a pixel whose depth differs from the geometric mean of its
// 5-pixel window by more than 2 %), its prefix sum, and each pixel p swept by its own disparity
// towards the other end of the range: where the sums at p and at the swept p' differ, an edge
// lies in between, so the views of the range may see behind p what neither end holds. Returns
// those pixels of both end views (each swept towards the other) as a percentage of the view.
double erosionHolesPercent(const SourceDepth& left, double bLeft, const SourceDepth& right,
                           double bRight, const RailDisparity& d);

// Reprojection: both end views' pixels moved into the middle view (neighbours continuing one
// surface, depth within 2 %, cover the span between them; where a source saw nothing it saw the
// background, moved as if at infinity); a hole is a middle-view pixel nothing covers. Returns
// holes as a percentage of the view.
double reprojectionHolesPercent(const SourceDepth& left, double bLeft, const SourceDepth& right,
                                double bRight, double bMiddle, const RailDisparity& d);

// Why the set has the views it has, for the report.
struct SourceChoice {
  int view;            // the source view (rail index)
  int rangeFirst = -1; // the range it splits (-1: an end of the rail)
  int rangeLast = -1;
  double holesPercent = 0;  // the heuristic's estimate for that range
};

struct HierarchyResult {
  std::vector<SourceChoice> chosen;   // sorted by view
  std::vector<SourceChoice> accepted; // ranges the heuristic passed (no split), with their estimate
  bool budgetStopped = false;         // ranges left untested when the budget ran out
};

// The iterative form of listing 3.4: ranges in a queue (breadth first), a range of views
// [a, b] with b - a > 1 split at (a + b) / 2 while its estimate exceeds thresholdPercent. The
// budget: at most maxSources views, and the accumulated source-view time below maxSources times
// the running average of the last five source-view times (the thesis's time budget; here both
// stop at the same count unless view times vary). renderDepth renders a source view's first
// layer and returns it with its time in ms.
HierarchyResult chooseHierarchicalSources(
    int views, int maxSources, double thresholdPercent, HoleHeuristic heuristic,
    const std::function<double(int view)>& offsetOf, const RailDisparity& d,
    const std::function<SourceDepth(int view, double& ms)>& renderDepth);

}  // namespace epivol
