#include "epipolar/HierarchicalSources.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

namespace epivol {
namespace {

constexpr double kSameSurface = 0.02;  // relative depth difference of one continuing surface

bool differ(float a, float b) { return std::abs(a - b) > kSameSurface * std::min(a, b); }

// Pixels of `v` whose sweep towards the view at bOther crosses a depth edge of their row.
std::uint64_t erodedPixels(const SourceDepth& v, double bSelf, double bOther, const RailDisparity& d) {
  const int w = v.width;
  std::vector<int> sum(static_cast<std::size_t>(w) + 1);
  std::uint64_t count = 0;
  for (int y = 0; y < v.height; ++y) {
    // Edge map: the depth against the geometric mean of its 5-pixel window (empty pixels in the
    // window make it an edge: a silhouette).
    for (int x = 0; x < w; ++x) {
      const float z = v.at(x, y);
      bool edge = false;
      if (z > 0) {
        double logSum = 0;
        int n = 0;
        for (int k = std::max(0, x - 2); k <= std::min(w - 1, x + 2); ++k) {
          const float zk = v.at(k, y);
          if (zk <= 0) {
            edge = true;
            break;
          }
          logSum += std::log(zk);
          ++n;
        }
        if (!edge) edge = differ(z, static_cast<float>(std::exp(logSum / n)));
      }
      sum[static_cast<std::size_t>(x) + 1] = sum[static_cast<std::size_t>(x)] + (edge ? 1 : 0);
    }
    for (int x = 0; x < w; ++x) {
      const float z = v.at(x, y);
      if (z <= 0) continue;
      const double moved = x + d.shift(bSelf, bOther, z);
      const int xp = static_cast<int>(std::clamp(std::lround(moved), 0l, static_cast<long>(w - 1)));
      // Prefix sums over [0, x] and [0, xp]: they differ when an edge lies between the two.
      if (sum[static_cast<std::size_t>(x) + 1] != sum[static_cast<std::size_t>(xp) + 1]) ++count;
    }
  }
  return count;
}

}  // namespace

double erosionHolesPercent(const SourceDepth& left, double bLeft, const SourceDepth& right,
                           double bRight, const RailDisparity& d) {
  const double pixels = 2.0 * left.width * left.height;
  if (pixels <= 0) return 0;
  const std::uint64_t n = erodedPixels(left, bLeft, bRight, d) + erodedPixels(right, bRight, bLeft, d);
  return 100.0 * static_cast<double>(n) / pixels;
}

double reprojectionHolesPercent(const SourceDepth& left, double bLeft, const SourceDepth& right,
                                double bRight, double bMiddle, const RailDisparity& d) {
  const int w = left.width, h = left.height;
  if (w <= 0 || h <= 0) return 0;
  std::vector<char> cover(static_cast<std::size_t>(w));
  std::uint64_t holes = 0;
  auto coverSpan = [&](double lo, double hi) {
    // Pixel centres j + 0.5 in [lo, hi).
    const int j0 = std::max(0, static_cast<int>(std::ceil(lo - 0.5)));
    const int j1 = std::min(w - 1, static_cast<int>(std::ceil(hi - 0.5)) - 1);
    for (int j = j0; j <= j1; ++j) cover[static_cast<std::size_t>(j)] = 1;
  };
  // Where a source saw nothing it saw the background: at infinity (1/z = 0), known as well.
  auto moved = [&](double b, int x, float z) {
    return x + 0.5 + d.k * (b - bMiddle) * ((z > 0 ? 1.0 / z : 0.0) - d.invFocus);
  };
  for (int y = 0; y < h; ++y) {
    std::fill(cover.begin(), cover.end(), 0);
    for (const auto* src : {&left, &right}) {
      const double b = src == &left ? bLeft : bRight;
      for (int x = 0; x < w; ++x) {
        const float z = src->at(x, y);
        const double xm = moved(b, x, z);
        coverSpan(xm - 0.5, xm + 0.5);
        if (x + 1 < w) {
          const float z1 = src->at(x + 1, y);
          const bool bothEmpty = z <= 0 && z1 <= 0;
          if (bothEmpty || (z > 0 && z1 > 0 && !differ(z, z1))) {
            const double xm1 = moved(b, x + 1, z1);
            coverSpan(std::min(xm, xm1), std::max(xm, xm1));
          }
        }
      }
    }
    for (char c : cover) holes += c ? 0 : 1;
  }
  return 100.0 * static_cast<double>(holes) / (static_cast<double>(w) * h);
}

HierarchyResult chooseHierarchicalSources(
    int views, int maxSources, double thresholdPercent, HoleHeuristic heuristic,
    const std::function<double(int view)>& offsetOf, const RailDisparity& d,
    const std::function<SourceDepth(int view, double& ms)>& renderDepth) {
  HierarchyResult result;
  std::map<int, SourceDepth> depth;
  std::deque<double> recentMs;  // the last five source-view times
  double totalMs = 0;
  auto render = [&](int view) {
    double ms = 0;
    depth[view] = renderDepth(view, ms);
    totalMs += ms;
    recentMs.push_back(ms);
    if (recentMs.size() > 5) recentMs.pop_front();
  };
  const int last = std::max(views - 1, 0);
  render(0);
  result.chosen.push_back({0});
  if (last > 0) {
    render(last);
    result.chosen.push_back({last});
  }
  std::deque<std::pair<int, int>> ranges;
  if (last > 1) ranges.push_back({0, last});
  while (!ranges.empty()) {
    const auto [a, b] = ranges.front();
    ranges.pop_front();
    if (b - a < 2) continue;
    const double average = std::accumulate(recentMs.begin(), recentMs.end(), 0.0) /
                           static_cast<double>(std::max<std::size_t>(recentMs.size(), 1));
    if (static_cast<int>(result.chosen.size()) >= maxSources || totalMs >= maxSources * average) {
      result.budgetStopped = true;
      break;
    }
    const int m = (a + b) / 2;
    const double holes =
        heuristic == HoleHeuristic::Erosion
            ? erosionHolesPercent(depth.at(a), offsetOf(a), depth.at(b), offsetOf(b), d)
            : reprojectionHolesPercent(depth.at(a), offsetOf(a), depth.at(b), offsetOf(b), offsetOf(m), d);
    // The text's test (the listing's `if H < Ht` is inverted): split while holes exceed it.
    if (holes > thresholdPercent) {
      render(m);
      result.chosen.push_back({m, a, b, holes});
      ranges.push_back({a, m});
      ranges.push_back({m, b});
    } else {
      result.accepted.push_back({m, a, b, holes});
    }
  }
  std::sort(result.chosen.begin(), result.chosen.end(),
            [](const SourceChoice& x, const SourceChoice& y) { return x.view < y.view; });
  return result;
}

}  // namespace epivol
