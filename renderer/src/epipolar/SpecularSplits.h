#pragma once
// Piecewise specular (thesis 3.5, listings 3.15-3.17): where along the rail a source sample's
// Blinn-Phong term is evaluated. The compute interpolator (shaders/interpolate.comp.glsl,
// SPEC_PIECEWISE) does the same arithmetic per sample; this is its CPU statement, tested
// without GL (tests/unit/specular_splits_test.cpp).
//
// Positions are in the source camera's view space. All cameras of the rail share its
// orientation, so the camera at rail offset b sits at (b - b_s, 0, 0) and the light direction is
// the same in every view.
#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

namespace epivol::specular {

// The rail offset b where the reflected light ray of surface point p (normal n, unit direction
// towards the light l) comes nearest the rail in angle: the maximum over b of R . V(b), with V(b)
// the unit vector from p to the camera at b. Where the ray meets the rail (thesis listing 3.15)
// that is the meeting point; the thesis's test that the ray's distance to the rail be exactly 0
// fails in floating point for almost every sample (the ray leaves the epipolar plane), so the
// nearest approach in angle replaces it. Closed form: with u = b - b_s - p.x along the rail and
// q = p.y^2 + p.z^2, R . V is stationary at u = R.x q / r, r = -(R.y p.y + R.z p.z), a maximum when
// r > 0 (the ray heads towards the rail, not away). None when it heads away or the surface faces
// away from the light.
inline std::optional<double> highlightOffset(glm::dvec3 p, glm::dvec3 n, glm::dvec3 l, double sourceOffset) {
  const double nl = glm::dot(n, l);
  if (!(nl > 0.0)) return std::nullopt;
  const glm::dvec3 r = 2.0 * nl * n - l;  // reflect(-l, n)
  const double q = p.y * p.y + p.z * p.z;
  const double towards = -(r.y * p.y + r.z * p.z);
  if (!(towards > 1e-12 * std::sqrt(q))) return std::nullopt;
  return r.x * q / towards + sourceOffset + p.x;
}

// The view of `views` (view i at offset b0 + i * step) nearest offset b, when it lies strictly
// inside the rail (an end view is a split anyway); -1 otherwise.
inline int peakView(double b, double b0, double step, int views) {
  if (views < 3 || step == 0.0 || !std::isfinite(b)) return -1;
  const double v = std::round((b - b0) / step);
  return v >= 1.0 && v <= views - 2.0 ? static_cast<int>(v) : -1;
}

// The rail positions t in [0, 1] (t = view / (views - 1)) at which a sample's specular term is
// evaluated, in order: both ends and `splits` between them, one of which sits at the peak view
// (-1: none, then the splits are even). Thesis listing 3.16 (GenerateEpipolarSplits) with its
// split count being splits + 2: the splits left of the peak divide [0, t_peak] evenly and those
// right of it [t_peak, 1], the peak's index being round(t_peak (splits + 1)) kept in 1..splits.
// The listing's own index, kept in 0..count-2, can drop t = 0 (a peak near the left end makes the
// first position the peak), leaving views before it without a value; here both ends stay.
inline int peakIndex(double tPeak, int splits) {
  return std::clamp(static_cast<int>(std::lround(tPeak * (splits + 1))), 1, splits);
}

inline std::vector<double> splitPositions(int peak, int views, int splits) {
  std::vector<double> t(static_cast<std::size_t>(splits) + 2);
  const int pieces = splits + 1;
  if (peak < 0 || views < 3) {
    for (int k = 0; k <= pieces; ++k) t[k] = double(k) / pieces;
    return t;
  }
  const double tp = double(peak) / (views - 1);
  const int c = peakIndex(tp, splits);
  for (int k = 0; k <= c; ++k) t[k] = tp * k / c;
  for (int k = c + 1; k <= pieces; ++k) t[k] = tp + (1.0 - tp) * (k - c) / (pieces - c);
  t[c] = tp;
  t[pieces] = 1.0;
  return t;
}

}  // namespace epivol::specular
