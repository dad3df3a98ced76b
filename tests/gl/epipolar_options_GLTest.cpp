// The epipolar options issue 9 found untested, each checked against what it must not change or
// against the reference: layer reduction peels what probing found (and probes again on its
// interval), coalescing costs no accuracy, specular and depth output agree with deferred's, and
// the GPU quilt puts every view in the tile the layout names.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

constexpr int kW = 64, kH = 48, kViews = 8;

using test::counter;
using test::Frame;
using test::meanPsnr;

Frame render(Renderer::SceneId id, const CameraRail& rail, RenderOptions opt) {
  opt.width = kW;
  opt.height = kH;
  return test::renderViews(id, rail, opt);
}

bool sameViews(const Frame& a, const Frame& b) {
  for (size_t v = 0; v < a.views.size(); ++v)
    if (a.views[v].rgba != b.views[v].rgba) return false;
  return true;
}

CameraRail atriumRail() {
  RailParams p = defaultRailFor(builtinScene("atrium", 0).worldBounds(), kViews,
                                static_cast<double>(kW) / kH);
  p.baseline *= 3;  // deeper disocclusions: more layers matter
  return CameraRail(p);
}

RenderOptions dualPeeled() {
  RenderOptions o;
  o.pipeline = Pipeline::Dual;
  o.acquisition = Acquisition::Peel;  // layer reduction plans peeling only
  return o;
}

// Without reduction every frame probes (peels until a query counts nothing); with it, frames
// after the first peel the layers the last one found, and every LayerPlan::kProbeInterval-th
// frame one more (which is empty on an unchanged scene and changes nothing).
TEST(LayerReduction, PlansTheProbedLayersAndProbesOnItsInterval) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  const CameraRail rail = atriumRail();
  RenderOptions probing = dualPeeled();
  probing.layerReduction = false;
  const Frame probed = render(id, rail, probing);
  const double layers0 = counter(probed.stats, "layers_source0");
  const double layers1 = counter(probed.stats, "layers_source1");
  ASSERT_GE(layers0, 2.0) << "the rail must need more than one layer for this test";

  const RenderOptions reducing = dualPeeled();
  int probes = 0;
  for (int frame = 0; frame < 10; ++frame) {
    const Frame f = render(id, rail, reducing);
    EXPECT_TRUE(sameViews(f, probed)) << "frame " << frame;
    // The probing frame's counts plan the first of these already (same scene, rail, sizes).
    EXPECT_EQ(counter(f.stats, "layer_reduction"), 1) << "frame " << frame;
    const double got0 = counter(f.stats, "layers_source0"), got1 = counter(f.stats, "layers_source1");
    // The plan is the non-empty layers probing found; a probe frame peels one more.
    const bool planned = got0 == layers0 && got1 == layers1;
    const bool probe = got0 == layers0 + 1 && got1 == layers1 + 1;
    EXPECT_TRUE(planned || probe) << "frame " << frame << ": " << got0 << ", " << got1
                                  << " layers against probed " << layers0 << ", " << layers1;
    probes += probe ? 1 : 0;
  }
  EXPECT_EQ(probes, 1) << "one probe frame in 10 (interval 8)";
  renderer().release(id);
}

// Coalescing (thesis 3.4.3) draws runs of one plane as one quad: fewer records (at 64 x 48 runs
// are short: 1103 against 1739 here; 6x fewer at 420 x 560), the same views to within a
// fraction of a dB.
TEST(Coalescing, FewerRecordsAtTheSameError) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  const CameraRail rail = atriumRail();
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  const Frame reference = render(id, rail, ref);
  RenderOptions on;
  on.pipeline = Pipeline::Dual;
  RenderOptions off = on;
  off.coalesce = false;
  const Frame coalesced = render(id, rail, on);
  const Frame single = render(id, rail, off);
  const double pOn = meanPsnr(coalesced, reference), pOff = meanPsnr(single, reference);
  std::printf("coalescing on %.2f dB (%g records), off %.2f dB (%g records)\n", pOn,
              counter(coalesced.stats, "active_pixels"), pOff, counter(single.stats, "active_pixels"));
  EXPECT_LT(counter(coalesced.stats, "active_pixels"), 0.8 * counter(single.stats, "active_pixels"));
  EXPECT_GT(pOn, pOff - 0.3);
  renderer().release(id);
}

// A shiny box in front of a wall, lit so that the highlight moves along the rail.
SceneData shinyScene() {
  SceneData s;
  s.name = "shiny";
  Material shiny = test::flatMaterial({0.6f, 0.3f, 0.2f});
  shiny.specularColor = glm::vec3(0.8f);
  shiny.specularExponent = 24.0f;
  s.materials.push_back(shiny);
  test::addQuad(s, {0.0, 0.0, -3.0}, 4.0, 3.0);
  test::addBox(s, {0.0, 0.0, -1.0}, {0.5, 0.5, 0.5});
  return s;
}

CameraRail shinyRail() {
  return CameraRail(test::testRail({0, 0, 3}, {0, 0, -1}, kViews, 1.5, static_cast<double>(kW) / kH, 0.5, 12));
}

// Epipolar specular is Blinn-Phong at each fragment's own view: it must agree with deferred's
// per-view specular about as well as the diffuse image does, and differ from no specular.
TEST(EpipolarSpecular, AgreesWithDeferredPerView) {
  const auto id = renderer().makeResident(shinyScene());
  const CameraRail rail = shinyRail();
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  ref.specular = true;
  const Frame reference = render(id, rail, ref);
  RenderOptions dual;
  dual.pipeline = Pipeline::Dual;
  const Frame matte = render(id, rail, dual);
  dual.specular = true;
  const Frame shiny = render(id, rail, dual);
  const double withSpec = meanPsnr(shiny, reference), without = meanPsnr(matte, reference);
  std::printf("against deferred with specular: dual specular %.2f dB, dual without %.2f dB\n", withSpec, without);
  EXPECT_GT(withSpec, 35.0);
  EXPECT_GT(withSpec, without + 5.0) << "the highlight is missing or misplaced";
  renderer().release(id);
}

// Depth output (EXR Z) of the epipolar volume: the view-axis distance of the visible surface,
// as deferred writes it, wherever both cover the pixel.
TEST(EpipolarDepth, MatchesDeferredDepth) {
  const auto id = renderer().makeResident(shinyScene());
  const CameraRail rail = shinyRail();
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  ref.depth = true;
  const Frame reference = render(id, rail, ref);
  RenderOptions dual;
  dual.pipeline = Pipeline::Dual;
  dual.depth = true;
  const Frame epi = render(id, rail, dual);
  long both = 0, close = 0;
  for (int v = 0; v < kViews; ++v) {
    const auto& a = epi.views[static_cast<size_t>(v)].depth;
    const auto& b = reference.views[static_cast<size_t>(v)].depth;
    ASSERT_EQ(a.size(), static_cast<size_t>(kW * kH));
    ASSERT_EQ(b.size(), a.size());
    for (size_t i = 0; i < a.size(); ++i) {
      if (!std::isfinite(a[i]) || !std::isfinite(b[i])) continue;
      ++both;
      close += std::abs(a[i] - b[i]) < 0.01 * b[i];
    }
  }
  EXPECT_GT(both, static_cast<long>(kViews) * kW * kH * 9 / 10) << "depth missing where deferred has it";
  EXPECT_GT(close, both * 97 / 100) << close << " of " << both << " within 1 %";
  renderer().release(id);
}

// The quilt assembled on the GPU holds view i exactly in the tile QuiltLayout names for it
// (view 0 bottom-left, rows from the bottom), for each layout of the volume.
TEST(QuiltTiles, EachViewInItsTile) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  const CameraRail rail = atriumRail();
  for (Pipeline p : {Pipeline::Deferred, Pipeline::Dual}) {
    RenderOptions o;
    o.pipeline = p;
    const Frame f = render(id, rail, o);
    const QuiltLayout layout = makeQuiltLayout(kViews, kW, kH, {3, 3});
    const ImageF quilt = renderer().readQuilt(layout);
    ASSERT_EQ(quilt.width, 3 * kW);
    ASSERT_EQ(quilt.height, 3 * kH);
    for (int v = 0; v < kViews; ++v) {
      long wrong = 0;
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
          for (int c = 0; c < 4; ++c)
            wrong += quilt.pixel(layout.tileX(v) + x, layout.tileY(v) + y)[c] !=
                     f.views[static_cast<size_t>(v)].pixel(x, y)[c];
      EXPECT_EQ(wrong, 0) << pipelineName(p) << " view " << v;
    }
    // The ninth tile holds no view: transparent black.
    EXPECT_EQ(quilt.pixel(layout.tileX(8) + 1, layout.tileY(8) + 1)[3], 0.0f);
  }
  renderer().release(id);
}

}  // namespace
