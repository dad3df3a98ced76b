#pragma once
// Coverage extent's automatic choice (--coverage auto; docs/PIPELINES.md "Thin geometry"): whether
// a frame has triangles that the sweep of shaders/coverage.geom.glsl would take, so that a scene
// without thin geometry pays nothing for it. CPU only, from the triangles' shapes (tested
// without GL in tests/unit/thin_geometry_test.cpp).
//
// The sweep takes a triangle narrower than a pixel across and at least two pixels long. On
// screen that depends on the distance; in the triangle's own terms it is its altitude a over
// its longest edge L (its width) and L itself: at k pixels per unit of length it is thin when
// a k < 1 <= L k / 2, a range of k that is empty unless L > 2a (a needle or a strip's half;
// the ones kept have L > 3a, a margin against rounding).
// NeedleHistogram keeps a primitive's triangles by (log2 a, log2 L), so a frame asks how many
// may be thin over the range of k its instances span, in constant time per instance.
//
// Shape alone does not make a thin object: the facets of a dense column are as narrow as a
// comb's strips, but each one's neighbours cover what it does not. thinCapable() keeps only the
// needle-shaped triangles one of whose two long edges is open (no other triangle shares it) or
// a crease (the two faces turn by more than kCreaseDegrees): an edge where the object can end
// on screen. A strip's halves (the shared diagonal is coplanar, its sides open), a needle, a
// thin box's faces qualify; a smooth mesh's slivers do not. The sweep takes only these.
#include <array>
#include <cstdint>
#include <vector>

#include "epivol/Scene.h"

namespace epivol {

inline constexpr double kCreaseDegrees = 45.0;

// Per triangle of `primitive` (indices / 3 of them): 1 where it may be a thin object's, else 0.
std::vector<std::uint8_t> thinCapable(const Primitive& primitive);

class NeedleHistogram {
 public:
  static constexpr int kBins = 48;     // log2 of a length, from 2^kLowest
  static constexpr int kLowest = -28;  // 2^-28 .. 2^20 units

  // Counts the triangles `capable` marks (thinCapable's result).
  static NeedleHistogram of(const Primitive& primitive, const std::vector<std::uint8_t>& capable);

  // Triangles that may be thin at some scale within [kLow, kHigh] pixels per unit (conservative:
  // a bin counts when any length it holds could be).
  std::uint64_t thinWithin(double kLow, double kHigh) const;

  std::uint64_t needles() const { return needles_; }  // the capable triangles counted

 private:
  std::array<std::uint32_t, kBins * kBins> counts_{};  // [altitude bin * kBins + length bin]
  std::uint64_t needles_ = 0;
};

}  // namespace epivol
