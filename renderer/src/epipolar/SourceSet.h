#pragma once
// The source set: which cameras of the rail acquire source layers (thesis 3.3.1: the centre, or
// the two ends for dual), and which views each one serves. A view is served by the source
// nearest to it; the other source adds there only what the nearer one may lack (see
// shaders/interpolate.comp.glsl). Written for one or two sources; more (hierarchical) would
// split the rail into ranges the same way.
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
  int first = 0, last = 0;  // the views this source is nearest to (ties: both)
  bool hasOther = false;    // another source covers the rest
  double otherOffset = 0;   // that source's b
  int otherView = -1;       // the view it renders itself, or -1
};

inline ServedViews servedViews(const std::vector<SourceCamera>& sources, size_t s, const CameraRail& rail) {
  const int n = rail.views();
  ServedViews v;
  v.last = n - 1;
  if (sources.size() < 2 || n < 2) return v;
  const bool left = sources[s].row < 0.5 * (n - 1);
  v.hasOther = true;
  v.otherOffset = left ? rail.offset(n - 1) : rail.offset(0);
  v.otherView = left ? n - 1 : 0;
  v.first = left ? 0 : n / 2;
  v.last = left ? (n - 1) / 2 : n - 1;
  return v;
}

}  // namespace epivol
