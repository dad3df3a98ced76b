#pragma once
// A rendered frame as GL tests compare it: the report and every view read back, the difference
// of two such frames, their mean PSNR, and a report counter that must be there.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "Evaluation.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "support/NoGlErrors.h"

namespace epivol::test {

struct Frame {
  FrameStats stats;
  std::vector<ImageF> views;
};

inline Frame renderViews(Renderer::SceneId id, const CameraRail& rail, const RenderOptions& opt) {
  Frame f;
  f.stats = renderer().renderFrame(id, rail, opt);
  for (int v = 0; v < rail.views(); ++v) f.views.push_back(renderer().readView(v));
  return f;
}

// The same as 8-bit sRGB views, as bench compares them (bench::evaluate).
struct Frame8 {
  FrameStats stats;
  std::vector<Image8> views;
};

inline Frame8 renderViews8(Renderer::SceneId id, const CameraRail& rail, const RenderOptions& opt) {
  Frame8 f;
  f.stats = renderer().renderFrame(id, rail, opt);
  f.views = bench::readViews8(renderer(), rail.views());
  return f;
}

// PSNR of the views strictly between the two end views (a dual rail's source views), from their
// mean squared error: infinite only when every one of them matches its reference exactly (a mean
// of per-view PSNRs is infinite as soon as one view is).
inline double middlePsnr(const bench::QualityReport& q) {
  double sum = 0;
  int n = 0;
  for (size_t v = 1; v + 1 < q.perView.size(); ++v, ++n) sum += q.perView[v].q.mse;
  if (n == 0) return 0.0;
  return sum == 0 ? std::numeric_limits<double>::infinity() : 10 * std::log10(255.0 * 255.0 / (sum / n));
}

struct Difference {
  double maxAbs = 0;
  long pixels = 0;  // pixels with any channel different
};

inline Difference difference(const Frame& a, const Frame& b) {
  Difference d;
  for (size_t v = 0; v < a.views.size(); ++v) {
    const auto& x = a.views[v].rgba;
    const auto& y = b.views[v].rgba;
    EXPECT_EQ(x.size(), y.size());
    for (size_t i = 0; i + 3 < x.size() && i + 3 < y.size(); i += 4) {
      double m = 0;
      for (size_t c = 0; c < 4; ++c) m = std::max(m, static_cast<double>(std::abs(x[i + c] - y[i + c])));
      d.maxAbs = std::max(d.maxAbs, m);
      d.pixels += m > 0;
    }
  }
  return d;
}

// Mean over the views of PSNR on 8-bit sRGB (as bench measures), capped at 99 dB.
inline double meanPsnr(const Frame& test, const Frame& ref) {
  double sum = 0;
  for (size_t v = 0; v < test.views.size(); ++v)
    sum += std::min(99.0, psnr(toSrgb8(test.views[v]), toSrgb8(ref.views[v])));
  return sum / static_cast<double>(test.views.size());
}

inline double counter(const FrameStats& s, const std::string& name) {
  auto it = s.counters.find(name);
  EXPECT_NE(it, s.counters.end()) << "no counter " << name;
  return it == s.counters.end() ? -1.0 : it->second;
}

}  // namespace epivol::test
