// The extended depth offset (thesis 3.4.1, lines 2300-2350), shared by depth peeling and the
// single-pass resolve so both form layers with the same arithmetic: a fragment at linear depth z
// belongs to a layer behind a surface at depth prev only if z > prev + max(delta, 1e-6 prev),
// delta = prev s / (E - s), s twice the pixel footprint at prev, E the rail length. Geometry
// closer behind its occluder than delta is visible from no camera on the rail. The relative
// epsilon keeps the previous surface itself from being taken again.
#include "coverage_code.glsl"

uniform int uDepthOffset;   // extended depth offset on/off (for measurement)
uniform float uPixelScale;  // s / d: twice the pixel footprint per unit depth
uniform float uRailLength;  // E

// With `cover` the fraction of its pixel the surface at prev covers (1: all of it): a narrower
// occluder hides less, so its offset is that of a pixel footprint shrunk to it.
bool behindLayerCovering(float z, float prev, float cover) {
  float delta = 0.0;
  if (uDepthOffset != 0) {
    float s = uPixelScale * prev * cover;
    delta = s >= uRailLength ? 3.0e38 : prev * s / (uRailLength - s);
  }
  return z > prev + max(delta, prev * 1.0e-6);
}

bool behindLayer(float z, float prev) { return behindLayerCovering(z, prev, 1.0); }

// With coverage extent (coverage.geom.glsl), layer k + 1 of a pixel follows layer k, whose
// colour alpha `prevAlpha` (coverage_code.glsl) tells a sample with an extent (|alpha| > 1.5:
// a thin triangle's, or one where an open edge, a crease or an alpha edge crosses its pixel) and a band's
// (alpha < 0: the sweep's or an alpha band). The ordinary layers come first and the bands'
// after them, whatever their depths:
//   - after a sample without an extent, the extended depth offset as without the sweep; after
//     one with, the offset of an occluder as wide as its extent, crease ends opened (what lies behind it shows
//     beside it from cameras nearer than a whole pixel's offset would say);
//   - the nearest band follows the last ordinary layer at any depth, and nothing follows it: one
//     band layer a pixel (the nearest thin thing beside its centre; more measured 50 % slower on
//     the main job for the arches' and columns' grazing facets stacked behind it).
bool followsLayer(float z, bool band, float prev, float prevAlpha) {
  bool prevBand = prevAlpha < 0.0;
  if (prevBand) return false;
  if (band) return true;
  vec2 span = coverageJoinSpan(decodeCoverage(prevAlpha));
  return behindLayerCovering(z, prev, max(span.y - span.x, 1.0 / 31.0));
}
