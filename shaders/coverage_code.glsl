// Coverage extent's code (docs/PIPELINES.md "Coverage extent"): what a source sample records of
// where in its pixel its surface lies along the row, written by source_sample.glsl
// (coverageCode) into the colour's alpha (under resolve shading the normal's w) and read by the
// layers' depth offset (depth_offset.glsl) and the compute interpolator (interpolate.comp.glsl).
//
// 1 (|code| < 1.5): no extent, the whole pixel. Otherwise 2 + 32 lo + hi, the extent
// [lo / 31, hi / 31] of the pixel, negated for a band's sample (one that misses its centre). An
// ordinary sample covers its centre (lo <= 15, hi >= 16), which leaves a bit on each side: set
// where that end is a crease of its triangle (coverage.geom.glsl), where its face meets another
// face of the same solid. A lone side ends at a crease as at an open edge, but a join across it
// stands: the face beyond has its own samples.
#ifndef COVERAGE_CODE_GLSL
#define COVERAGE_CODE_GLSL
struct CoverageExtent {
  vec2 span;     // [lo, hi] of the pixel, (0, 1) without an extent
  bool recorded; // an extent was recorded
  bool band;     // a band's sample: misses its pixel centre
  bvec2 crease;  // ends at a crease (ordinary samples only)
};

float encodeCoverage(vec2 q31, bool band, bvec2 crease) {
  if (band) return -(2.0 + 32.0 * q31.x + q31.y);
  float lo = min(q31.x, 15.0) + (crease.x ? 16.0 : 0.0);
  float hi = max(q31.y, 16.0) - 16.0 + (crease.y ? 16.0 : 0.0);
  return 2.0 + 32.0 * lo + hi;
}

CoverageExtent decodeCoverage(float a) {
  CoverageExtent e;
  e.span = vec2(0.0, 1.0);
  e.recorded = abs(a) >= 1.5;
  e.band = a < 0.0;
  e.crease = bvec2(false);
  if (!e.recorded) return e;
  int code = int(abs(a) + 0.5) - 2;
  int lo = code >> 5, hi = code & 31;
  if (!e.band) {
    e.crease = bvec2(lo >= 16, hi >= 16);
    lo &= 15;
    hi = 16 + (hi & 15);
  }
  e.span = vec2(float(lo), float(hi)) / 31.0;
  return e;
}

// The part of the pixel the sample's surface goes on over, for joins and the depth offset: its
// extent with the crease ends opened.
vec2 coverageJoinSpan(CoverageExtent e) {
  return vec2(e.crease.x ? 0.0 : e.span.x, e.crease.y ? 1.0 : e.span.y);
}
#endif
