// Piecewise specular (--spec-mode piecewise, thesis 3.5) against per-fragment specular and the
// reference with specular: on a glossy plane (one normal, a highlight sweeping across it) more
// splits converge towards per-fragment; on builtin:highlights (glossy balls, chrome spheres, a
// ring and panels, exponents 64-2048) eight splits beat one against deferred --specular on; the
// options are refused where they cannot work; and every shared-memory variant links (32 splits
// need the halved segment; a shader over the limit fails to link).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;
using test::Frame;
using test::meanPsnr;

constexpr int kW = 64, kH = 48, kViews = 16;

Frame render(Renderer::SceneId id, const CameraRail& rail, RenderOptions opt) {
  opt.width = kW;
  opt.height = kH;
  return test::renderViews(id, rail, opt);
}

RenderOptions dual(SpecularMode mode, int splits = 4) {
  RenderOptions o;
  o.pipeline = Pipeline::Dual;
  o.specular = true;
  o.specularMode = mode;
  o.specularSplits = splits;
  return o;
}

struct Highlights {
  Renderer::SceneId id;
  CameraRail rail;
};

Highlights highlights() {
  const SceneData scene = builtinScene("highlights", 0);
  RailParams p = defaultRailFor(scene.worldBounds(), kViews, static_cast<double>(kW) / kH, scene.viewHint);
  return {renderer().makeResident(scene), CameraRail(p)};
}

}  // namespace

// A glossy plane filling the view, turned to face the half vector between the light and the
// rail's centre: its highlight sweeps across it along the rail, and all its samples share one
// normal, so piecewise and per-fragment specular differ only by the interpolation along the rail.
SceneData glossyPlane() {
  SceneData s;
  s.name = "glossy-plane";
  Material m = test::flatMaterial({0.05f, 0.05f, 0.06f});
  m.specularColor = glm::vec3(1.0f);
  m.specularExponent = 400.0f;
  s.materials.push_back(m);
  test::addQuad(s, {0.0, 0.0, -1.0}, 4.0, 3.0);
  const glm::dvec3 towardLight = glm::normalize(glm::dvec3(0.35, 0.9, 0.45));  // the renderer's light
  const glm::dvec3 n = glm::normalize(towardLight + glm::normalize(glm::dvec3(0, 0, 3) - glm::dvec3(0, 0, -1)));
  const glm::dvec3 axis = glm::normalize(glm::cross(glm::dvec3(0, 0, 1), n));
  s.instances.back().world = glm::rotate(s.instances.back().world, std::acos(n.z), axis);
  return s;
}

// Splits interpolate the lobe linearly along the rail: the fewer, the more a highlight narrower
// than their spacing is flattened. Against per-fragment specular the error must fall with every
// step from 1 to 4 to 32 splits, and 32 must come close.
TEST(PiecewiseSpecular, ConvergesTowardsFragmentWithMoreSplits) {
  const auto id = renderer().makeResident(glossyPlane());
  const CameraRail rail(test::testRail({0, 0, 3}, {0, 0, -1}, kViews, 2.0, static_cast<double>(kW) / kH, 0.5, 12));
  const Frame fragment = render(id, rail, dual(SpecularMode::Fragment));
  std::vector<double> db;
  for (int splits : {1, 4, 32}) db.push_back(meanPsnr(render(id, rail, dual(SpecularMode::Piecewise, splits)), fragment));
  std::printf("glossy plane, piecewise against fragment: 1 split %.2f dB, 4 splits %.2f dB, 32 splits %.2f dB\n",
              db[0], db[1], db[2]);
  // Measured on llvmpipe: 28.7, 41.5 and 61.0 dB. Without the split at the peak (even splits)
  // the mean error is lower at few splits (30.8, 46.7, 60.8 dB: a narrow lobe spread linearly
  // from its peak over a long interval costs more than missing it in most views); what the peak
  // split buys is brightness, tested below.
  EXPECT_GT(db[1], db[0] + 5.0);
  EXPECT_GT(db[2], db[1] + 5.0);
  EXPECT_GT(db[2], 50.0);
  renderer().release(id);
}

// What the split at the peak is for (thesis 3.5: evenly spread splits "probably result in a
// reduced intensity or missing specular highlight"): with one split, every view's brightest
// highlight pixel must keep most of its per-fragment brightness, since some sample peaks at that
// view and is evaluated there. Even splits (0, 0.5, 1) keep it only near those three views:
// measured, the dimmest view keeps 0.995 with the peak split and 0.57 without.
TEST(PiecewiseSpecular, OneSplitKeepsEveryViewsHighlightPeak) {
  const auto id = renderer().makeResident(glossyPlane());
  const CameraRail rail(test::testRail({0, 0, 3}, {0, 0, -1}, kViews, 2.0, static_cast<double>(kW) / kH, 0.5, 12));
  const Frame fragment = render(id, rail, dual(SpecularMode::Fragment));
  const Frame piecewise = render(id, rail, dual(SpecularMode::Piecewise, 1));
  auto brightest = [](const ImageF& img) {
    float m = 0;
    for (size_t i = 0; i + 3 < img.rgba.size(); i += 4) m = std::max(m, img.rgba[i] + img.rgba[i + 1] + img.rgba[i + 2]);
    return m;
  };
  double worst = 1e9;
  for (int v = 0; v < kViews; ++v) worst = std::min(worst, double(brightest(piecewise.views[v]) / brightest(fragment.views[v])));
  std::printf("one split: the dimmest view keeps %.3f of its per-fragment highlight peak\n", worst);
  EXPECT_GT(worst, 0.85);
  renderer().release(id);
}

// Against the reference with specular (deferred, per view): 8 splits beat 1, and 1 split still
// beats no specular by far (the peak split keeps each highlight's brightest view).
TEST(PiecewiseSpecular, EightSplitsBeatOneAgainstDeferredSpecular) {
  const Highlights h = highlights();
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  ref.specular = true;
  const Frame reference = render(h.id, h.rail, ref);
  RenderOptions matte = dual(SpecularMode::Fragment);
  matte.specular = false;
  const double none = meanPsnr(render(h.id, h.rail, matte), reference);
  const double one = meanPsnr(render(h.id, h.rail, dual(SpecularMode::Piecewise, 1)), reference);
  const double eight = meanPsnr(render(h.id, h.rail, dual(SpecularMode::Piecewise, 8)), reference);
  const double fragment = meanPsnr(render(h.id, h.rail, dual(SpecularMode::Fragment)), reference);
  std::printf("against deferred with specular: none %.2f dB, piecewise 1 %.2f dB, 8 %.2f dB, fragment %.2f dB\n",
              none, one, eight, fragment);
  // Measured: none 21.4, 1 split 33.4, 8 splits 35.2, fragment 35.2 dB (the rest of the error is
  // the interpolation's, shared by all).
  EXPECT_GT(eight, one + 1.0);
  EXPECT_GT(one, none + 8.0);
  renderer().release(h.id);
}

// Centre acquisition, coalescing off and both split counts either side of the segment switch (4:
// the full segment of 256; 5 and 32: halved) all render, without GL errors, and differ from
// no specular: a variant over the shared-memory limit would fail to link here.
TEST(PiecewiseSpecular, EverySegmentVariantRenders) {
  const Highlights h = highlights();
  RenderOptions matte;
  matte.pipeline = Pipeline::Center;
  const Frame none = render(h.id, h.rail, matte);
  for (int splits : {4, 5, 32}) {
    for (bool coalesce : {true, false}) {
      RenderOptions o = dual(SpecularMode::Piecewise, splits);
      o.pipeline = Pipeline::Center;
      o.coalesce = coalesce;
      const Frame f = render(h.id, h.rail, o);
      EXPECT_GT(test::difference(f, none).pixels, 100) << splits << " splits, coalesce " << coalesce;
    }
  }
  test::expectNoGlError();
  renderer().release(h.id);
}

// The refusals, before anything is allocated: the geometry interpolator has no piecewise path,
// and the splits are bounded.
TEST(PiecewiseSpecular, RefusedWhereItCannotWork) {
  const RenderLimits& limits = renderer().limits();
  auto kindOf = [&](const RenderOptions& o) {
    try {
      estimateFrame(limits, o, kViews);
    } catch (const Error& e) {
      return std::make_pair(e.kind(), std::string(e.what()));
    }
    return std::make_pair(ErrorKind::Failure, std::string("accepted"));
  };
  RenderOptions o = dual(SpecularMode::Piecewise, 8);
  o.width = kW;
  o.height = kH;
  EXPECT_NO_THROW(estimateFrame(limits, o, kViews));
  o.interpolator = Interpolator::Geometry;
  auto [kind, what] = kindOf(o);
  EXPECT_EQ(kind, ErrorKind::BadInput) << what;
  EXPECT_NE(what.find("needs the compute interpolator"), std::string::npos) << what;
  o.specularMode = SpecularMode::Fragment;  // the geometry path shades per fragment
  EXPECT_NO_THROW(estimateFrame(limits, o, kViews));
  o = dual(SpecularMode::Piecewise, 0);
  o.width = kW;
  o.height = kH;
  std::tie(kind, what) = kindOf(o);
  EXPECT_EQ(kind, ErrorKind::BadInput) << what;
  EXPECT_NE(what.find("specular splits must be in 1..32"), std::string::npos) << what;
  o.specularSplits = kMaxSpecularSplits + 1;
  EXPECT_EQ(kindOf(o).first, ErrorKind::BadInput);
  o.specularSplits = kMaxSpecularSplits;
  EXPECT_NO_THROW(estimateFrame(limits, o, kViews));
}

// Bench's configuration words: `piecewise` turns specular on, `splits=N` sets the count.
TEST(PiecewiseSpecular, OptionWords) {
  RenderOptions o;
  EXPECT_TRUE(applyOptionWord(o, "piecewise"));
  EXPECT_TRUE(o.specular);
  EXPECT_EQ(o.specularMode, SpecularMode::Piecewise);
  EXPECT_TRUE(applyOptionWord(o, "splits=8"));
  EXPECT_EQ(o.specularSplits, 8);
  EXPECT_TRUE(applyOptionWord(o, "fragment"));
  EXPECT_EQ(o.specularMode, SpecularMode::Fragment);
  EXPECT_FALSE(applyOptionWord(o, "splits="));
  EXPECT_FALSE(applyOptionWord(o, "splits=x"));
  EXPECT_FALSE(applyOptionWord(o, "splits=-2"));
  RenderOptions a, b;
  b.specularSplits = 5;
  EXPECT_FALSE(a == b) << "frame reuse must see the splits";
}
