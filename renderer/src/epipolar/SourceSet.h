#pragma once
// The source set: which cameras of the rail acquire source layers (thesis 3.3.1: the centre, or
// the two ends for dual, or those hierarchical acquisition chooses: epipolar/HierarchicalSources.h),
// and which views each one serves. A view is served by the source nearest to it; a neighbouring
// source adds there only what the nearer one may lack (see shaders/interpolate.comp.glsl).
#include <cmath>
#include <vector>

#include "epipolar/SourceLayers.h"
#include "epivol/CameraRail.h"

namespace epivol {

inline std::vector<SourceCamera> sourceSet(const CameraRail& rail, bool dual) {
  const int n = rail.views();
  if (dual && n > 1) return {{rail.offset(0), 0.0}, {rail.offset(n - 1), static_cast<double>(n - 1)}};
  return {{0.0, 0.5 * (n - 1)}};
}

struct ServedViews {
  int touchFirst = 0, touchLast = 0;  // the views one dispatch of this source writes
  int first = 0, last = 0;  // of those, the views this source is nearest to (ties: both)
  bool hasOther = false;    // the rest of them are nearer another source
  double otherOffset = 0;   // that source's b
  size_t other = 0;         // and its index
  int otherView = -1;       // the view it renders itself, or -1
};

// The dispatches of source s (sources sorted by row): with one neighbour, one over the whole
// side it shares with it and the free side (dual: as before); with two (hierarchical), one per
// neighbour, each over the views between the two. Views beyond a neighbour are that
// neighbour's and farther sources'.
inline std::vector<ServedViews> servedViews(const std::vector<SourceCamera>& sources, size_t s,
                                            const CameraRail& rail) {
  const int n = rail.views();
  if (sources.size() < 2 || n < 2) return {ServedViews{0, n - 1, 0, n - 1}};
  const int row = static_cast<int>(std::lround(sources[s].row));
  auto side = [&](size_t other, int touchFirst, int touchLast) {
    const int orow = static_cast<int>(std::lround(sources[other].row));
    ServedViews v;
    v.touchFirst = touchFirst;
    v.touchLast = touchLast;
    v.hasOther = true;
    v.otherOffset = rail.offset(orow);
    v.other = other;
    v.otherView = orow;
    // Nearest to this source, ties to both.
    const int lo = std::min(row, orow), hi = std::max(row, orow);
    v.first = row < orow ? lo : (lo + hi + 1) / 2;
    v.last = row < orow ? (lo + hi) / 2 : hi;
    v.first = std::max(v.first, touchFirst);
    v.last = std::min(v.last, touchLast);
    return v;
  };
  const bool hasLeft = s > 0, hasRight = s + 1 < sources.size();
  if (!hasLeft) {
    ServedViews v = side(s + 1, 0, static_cast<int>(std::lround(sources[s + 1].row)));
    v.first = 0;
    return {v};
  }
  if (!hasRight) {
    ServedViews v = side(s - 1, static_cast<int>(std::lround(sources[s - 1].row)), n - 1);
    v.last = n - 1;
    return {v};
  }
  return {side(s - 1, static_cast<int>(std::lround(sources[s - 1].row)), row),
          side(s + 1, row + 1, static_cast<int>(std::lround(sources[s + 1].row)))};
}

}  // namespace epivol
