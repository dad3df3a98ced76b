// The compute interpolator against the geometry interpolator (the reference path): the same
// frames through both must agree, and each must keep the semantics the geometry path has
// (joins without cracks, silhouettes with precedence, exact source views, 1/z depth).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>

#include <glm/gtc/matrix_transform.hpp>

#include "Evaluation.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

using test::Frame8;

Frame8 render(Renderer::SceneId id, const CameraRail& rail, RenderOptions opt, Interpolator i) {
  opt.interpolator = i;
  return test::renderViews8(id, rail, opt);
}

// Sets an environment variable (or unsets it: null) for its lifetime, then restores it.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    value ? setenv(name, value, 1) : unsetenv(name);
  }
  ~ScopedEnv() { old_ ? setenv(name_, old_->c_str(), 1) : unsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

// A frame rendered with the switch `env` at 0, then at its default (unset).
template <class Render>
auto switchedOffThenOn(const char* env, Render render) {
  auto off = [&] {
    ScopedEnv e(env, "0");
    return render();
  }();
  ScopedEnv e(env, nullptr);
  auto on = render();
  return std::make_pair(std::move(off), std::move(on));
}

RenderOptions options(Pipeline p, int w, int h) {
  RenderOptions o;
  o.pipeline = p;
  o.width = w;
  o.height = h;
  return o;
}

// With one source (center) both interpolators resolve the same quads; they differ only where a
// pixel centre lies within float rounding of a quad edge (the rasterizer's fixed-point edge
// functions against the compute path's float spans) and in the depth between quad vertices.
// So nearly all pixels agree within 2 of 255 and the rest sit at silhouettes: measured 54.5-55.8
// dB between the two and 99.2-99.5 % of channels within 2 levels, bounded at 42 dB and 98 %.
TEST(Interpolators, ComputeMatchesGeometryWithOneSource) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  for (bool coalesce : {true, false})
    for (std::optional<double> focus : {std::optional<double>{}, std::optional<double>{6.0}}) {
      RailParams p = defaultRailFor(atrium.worldBounds(), 12, 96.0 / 72.0);
      p.focus = focus;
      const CameraRail rail(p);
      RenderOptions o = options(Pipeline::Center, 96, 72);
      o.coalesce = coalesce;
      o.coverage = Coverage::Point;  // the geometry interpolator has no coverage extent
      const Frame8 g = render(id, rail, o, Interpolator::Geometry);
      const Frame8 c = render(id, rail, o, Interpolator::Compute);
      const auto q = bench::evaluate(c.views, g.views);
      SCOPED_TRACE(std::string(coalesce ? "coalesced" : "per pixel") + (focus ? " off-axis" : " parallel"));
      EXPECT_GE(q.psnr.mean, 42.0);
      EXPECT_LT(q.holes.max, 0.002);
      size_t close = 0, total = 0;
      for (size_t v = 0; v < c.views.size(); ++v)
        for (size_t k = 0; k < c.views[v].rgba.size(); ++k, ++total)
          close += std::abs(int(c.views[v].rgba[k]) - int(g.views[v].rgba[k])) <= 2;
      EXPECT_GE(static_cast<double>(close) / total, 0.98);
      // Per pixel both capture the same records; coalesced, the compute path's runs reach 32
      // pixels where capture's geometry shader stops at 16 (contract::kComputeRunLimit).
      if (coalesce)
        EXPECT_LT(c.stats.counters.at("active_pixels"), g.stats.counters.at("active_pixels"));
      else
        EXPECT_EQ(c.stats.counters.at("active_pixels"), g.stats.counters.at("active_pixels"))
            << "both capture the same records";
    }
  renderer().release(id);
}

// The compute interpolator works a source row in segments of 256 samples (shared memory holds
// one at a time; 512 on llvmpipe, whose quads are in slots); its runs, joins and row colours must
// carry across a segment's ends as within one. At 600 pixels wide the rows have three segments
// (on llvmpipe, as it runs, two: so it runs with the quads in shared memory too); the columns
// around x = 256 and x = 512
// must agree with the geometry path (which has no segments) as the rest does: measured 47.4 dB
// between the two and 98.0-100 % of each column's channels within 2 levels, bounded at 42 dB
// and 95 %. (Reading each later segment's first sample one place off gives 41.0 dB; zeroing
// its colour, 30.1 dB.)
TEST(Interpolators, ComputeCarriesAcrossSegments) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  constexpr int kW = 600, kH = 120;
  const CameraRail rail(defaultRailFor(atrium.worldBounds(), 8, double(kW) / kH, atrium.viewHint));
  RenderOptions o = options(Pipeline::Center, kW, kH);
  o.coverage = Coverage::Point;  // the geometry interpolator has no coverage extent
  const Frame8 g = render(id, rail, o, Interpolator::Geometry);
  // As it runs, and with the quads in shared memory (on llvmpipe then segments of 256 as well).
  const auto [shared, asRun] = switchedOffThenOn("EPIVOL_QUAD_TEXELS", [&] { return render(id, rail, o, Interpolator::Compute); });
  for (const Frame8* c : {&asRun, &shared}) {
    SCOPED_TRACE(c == &shared ? "quads in shared memory" : "as it runs");
    EXPECT_GE(bench::evaluate(c->views, g.views).psnr.mean, 42.0);
    for (int x0 : {250, 506}) {
      for (int x = x0; x < x0 + 12; ++x) {
        size_t close = 0, total = 0;
        for (size_t v = 0; v < c->views.size(); ++v)
          for (int y = 0; y < kH; ++y)
            for (int ch = 0; ch < 3; ++ch, ++total) {
              const size_t k = (static_cast<size_t>(y) * kW + x) * 4 + ch;
              close += std::abs(int(c->views[v].rgba[k]) - int(g.views[v].rgba[k])) <= 2;
            }
        EXPECT_GE(static_cast<double>(close) / total, 0.95) << "column " << x;
      }
    }
  }
  renderer().release(id);
}

// The compute interpolator's workgroup is one SIMD group on llvmpipe (each lane every 8th view:
// fewer masked loops) and as many lanes as views on a GPU (gl::Capabilities::softwareLanes).
// Each view stays one lane's, its quads in the same order, so the views must be the same to the
// bit: with the GPU's rule (20 views: 24 lanes), 8 lanes and 4 (fewer than a segment's blocks),
// dual and center, source and resolve shading. Capture shares each segment's records out over
// the lanes, so every lane count splits them differently: their quads, and the order they are
// drawn in, must not change. (Clearing the blocks' occupancy one lane a block, which leaves four
// of eight stale with 4 lanes, fails it; so does taking a lane's first record one too late.)
TEST(Interpolators, ComputeLanesDoNotChangeTheViews) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  // 300 pixels wide: two segments a row, the first of 8 blocks.
  const CameraRail rail(defaultRailFor(atrium.worldBounds(), 20, 300.0 / 60.0, atrium.viewHint));
  for (Pipeline p : {Pipeline::Dual, Pipeline::Center})
    for (Shading shading : {Shading::Source, Shading::Resolve}) {
      RenderOptions o = options(p, 300, 60);
      o.shading = shading;
      std::vector<Frame8> frames;
      for (const char* lanes : {"0", "8", "4"}) {
        setenv("EPIVOL_COMPUTE_LANES", lanes, 1);
        frames.push_back(render(id, rail, o, Interpolator::Compute));
      }
      unsetenv("EPIVOL_COMPUTE_LANES");
      for (size_t f = 1; f < frames.size(); ++f)
        for (size_t v = 0; v < frames[0].views.size(); ++v)
          ASSERT_EQ(frames[f].views[v].rgba, frames[0].views[v].rgba)
              << "frame " << f << " view " << v << (p == Pipeline::Dual ? " dual" : " center")
              << (shading == Shading::Resolve ? " resolve" : " source");
    }
  renderer().release(id);
}

// Dual with single-pass acquisition draws a deeper layer's quad only where its source's first
// layer, the front, does not prove it hidden (FRONT_CULL in interpolate.comp.glsl, on with
// EPIVOL_FRONT_CULL=1): the depth tests left out are ones it would lose, so the views must be the
// same to the bit with the test off (the default), on a parallel and an off-axis rail, with source and resolve shading
// (point coverage: the test is off with coverage extent, whose samples may cover part of a pixel).
// The atrium's pillars stand before its walls: quads lie behind the front, and some are counted.
// Each view stops at the first such quad it finds hidden whole, the quads being ordered by the
// reach below which they are; where a segment holds too many to rank (EPIVOL_FRONT_ORDER=0:
// always), they stay in capture order and a view skips each one hidden whole. (A margin of -6
// pixels in place of +1.75 fails it, and so does stopping at the first hidden quad in capture
// order.)
TEST(Interpolators, FrontCullDoesNotChangeTheViews) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  for (bool offAxis : {false, true}) {
    RailParams p = defaultRailFor(atrium.worldBounds(), 16, 160.0 / 120.0, atrium.viewHint);
    if (offAxis) p.focus = glm::length(p.target - p.center);
    const CameraRail rail(p);
    for (Shading shading : {Shading::Source, Shading::Resolve}) {
      SCOPED_TRACE(std::string(offAxis ? "off-axis" : "parallel") + (shading == Shading::Resolve ? " resolve" : " source"));
      RenderOptions o = options(Pipeline::Dual, 160, 120);
      o.shading = shading;
      o.acquisition = Acquisition::SinglePass;
      o.coverage = Coverage::Point;  // with coverage extent the test is off (a sample may cover part of its pixel)
      const auto draw = [&] { return render(id, rail, o, Interpolator::Compute); };
      const Frame8 off = draw();
      const Frame8 on = [&] {
        ScopedEnv e("EPIVOL_FRONT_CULL", "1");
        return draw();
      }();
      const Frame8 unranked = [&] {
        ScopedEnv e("EPIVOL_FRONT_CULL", "1");
        ScopedEnv order("EPIVOL_FRONT_ORDER", "0");
        return draw();
      }();
      EXPECT_EQ(off.stats.counters.at("epipolar_front_quads"), 0);
      EXPECT_GT(on.stats.counters.at("epipolar_front_quads"), 0);
      for (size_t v = 0; v < on.views.size(); ++v) {
        ASSERT_EQ(on.views[v].rgba, off.views[v].rgba) << "view " << v;
        ASSERT_EQ(unranked.views[v].rgba, off.views[v].rgba) << "view " << v << ", in capture order";
      }
    }
  }
  renderer().release(id);
}

// On llvmpipe the pixel loop stores each texel as one 64-bit word and converts its colour to
// halves itself (LINE_WORDS in interpolate.comp.glsl; fewer instructions there than an image
// store of four 16-bit words and packHalf2x16). The views, read back as floats from the
// volume's halves, must be the same to the bit as with the image store (EPIVOL_LINE_WORDS=0):
// dual with source and resolve shading on a parallel and an off-axis rail, center, and
// piecewise specular highlights (bright colours). (Rounding the halves toward zero fails it.)
TEST(Interpolators, LineWordsDoNotChangeTheViews) {
  struct Case {
    const char* scene;
    Pipeline pipeline;
    Shading shading;
    bool offAxis, specular;
  };
  for (const Case& c : {Case{"atrium", Pipeline::Dual, Shading::Source, false, false},
                        Case{"atrium", Pipeline::Dual, Shading::Source, true, false},
                        Case{"atrium", Pipeline::Dual, Shading::Resolve, false, false},
                        Case{"atrium", Pipeline::Center, Shading::Source, false, false},
                        Case{"highlights", Pipeline::Dual, Shading::Source, false, true}}) {
    const SceneData scene = builtinScene(c.scene, 0);
    const auto id = renderer().makeResident(scene);
    RailParams p = defaultRailFor(scene.worldBounds(), 12, 160.0 / 120.0, scene.viewHint);
    if (c.offAxis) p.focus = glm::length(p.target - p.center);
    const CameraRail rail(p);
    RenderOptions o = options(c.pipeline, 160, 120);
    o.shading = c.shading;
    o.specular = c.specular;
    SCOPED_TRACE(std::string(c.scene) + (c.pipeline == Pipeline::Dual ? " dual" : " center") +
                 (c.shading == Shading::Resolve ? " resolve" : " source") + (c.offAxis ? " off-axis" : ""));
    o.interpolator = Interpolator::Compute;
    const auto [off, on] = switchedOffThenOn("EPIVOL_LINE_WORDS", [&] { return test::renderViews(id, rail, o); });
    renderer().release(id);
    EXPECT_EQ(off.stats.counters.at("epipolar_line_words"), 0);
    // On a GPU both frames take the image store: nothing to compare (CI runs on llvmpipe).
    if (on.stats.counters.at("epipolar_line_words") == 0) GTEST_SKIP() << "64-bit stores are for llvmpipe with 64-bit integers";
    for (size_t v = 0; v < on.views.size(); ++v) ASSERT_EQ(on.views[v].rgba, off.views[v].rgba) << "view " << v;
  }
}

// The rails on which each llvmpipe-only path of the compute interpolator must give the views of
// the path it replaces to the bit: dual with single pass (several layers a dispatch, both
// sources' layers asked) and with peeling, resolve shading, coverage extent, piecewise specular
// (segments of 128), center with the texels stored through the image (EPIVOL_LINE_WORDS=0), at
// 300 pixels wide (with the quads in slots one segment of 512, in shared memory two of 256) and
// 40 or 120 rows. `compare` gets each case's scene, rail and options and renders it as it needs.
struct SwitchCase {
  const char* name;
  const char* scene;
  Pipeline pipeline;
  int width, height;
  void (*set)(RenderOptions&);
  bool imageStores;
};
template <class Compare>
void forEachSwitchCase(Compare compare) {
  const SwitchCase cases[] = {
      {"dual single pass", "atrium", Pipeline::Dual, 300, 40, [](RenderOptions& o) { o.acquisition = Acquisition::SinglePass; }, false},
      {"dual peel", "atrium", Pipeline::Dual, 160, 120, [](RenderOptions& o) { o.acquisition = Acquisition::Peel; }, false},
      {"resolve", "atrium", Pipeline::Dual, 160, 120, [](RenderOptions& o) { o.shading = Shading::Resolve; }, false},
      {"extent", "pickets", Pipeline::Dual, 160, 120, [](RenderOptions& o) { o.coverage = Coverage::Extent; }, false},
      {"piecewise", "highlights", Pipeline::Dual, 300, 40,
       [](RenderOptions& o) {
         o.specular = true;
         o.specularMode = SpecularMode::Piecewise;
       },
       false},
      {"center, image stores", "atrium", Pipeline::Center, 300, 40, [](RenderOptions&) {}, true}};
  for (const SwitchCase& c : cases) {
    SCOPED_TRACE(c.name);
    const SceneData scene = builtinScene(c.scene, 0);
    const auto id = renderer().makeResident(scene);
    const CameraRail rail(defaultRailFor(scene.worldBounds(), 12, double(c.width) / c.height, scene.viewHint));
    RenderOptions o = options(c.pipeline, c.width, c.height);
    o.interpolator = Interpolator::Compute;
    c.set(o);
    {
      std::optional<ScopedEnv> imageStores;
      if (c.imageStores) imageStores.emplace("EPIVOL_LINE_WORDS", "0");
      compare(c, id, rail, o);
    }
    renderer().release(id);
    if (::testing::Test::IsSkipped() || ::testing::Test::HasFatalFailure()) return;
  }
}
// The capture's counters and every view of two frames, the same to the bit.
void expectSameFrames(const test::Frame& a, const test::Frame& b) {
  EXPECT_GT(a.stats.counters.at("active_pixels"), 0);
  for (const char* k : {"active_pixels", "epipolar_quads", "epipolar_rows", "epipolar_lacking_quads",
                        "epipolar_lacking_trimmed", "epipolar_front_quads"})
    EXPECT_EQ(a.stats.counters.at(k), b.stats.counters.at(k)) << k;
  ASSERT_EQ(a.views.size(), b.views.size());
  for (size_t v = 0; v < a.views.size(); ++v) ASSERT_EQ(a.views[v].rgba, b.views[v].rgba) << "view " << v;
}

// On llvmpipe the compute interpolator keeps a segment's quads in a storage buffer, a slot per
// workgroup, read through an image (QUAD_TEXELS in interpolate.comp.glsl: a gather where a
// shared-memory load is a loop over the lanes). The views must be the same to the bit as with the
// quads in shared memory (EPIVOL_QUAD_TEXELS=0), on forEachSwitchCase's rails.
TEST(Interpolators, QuadTexelsDoNotChangeTheViews) {
  forEachSwitchCase([](const SwitchCase& c, Renderer::SceneId id, const CameraRail& rail, const RenderOptions& o) {
    const auto [off, on] = switchedOffThenOn("EPIVOL_QUAD_TEXELS", [&] { return test::renderViews(id, rail, o); });
    EXPECT_EQ(off.stats.counters.at("epipolar_quad_texels"), 0);
    // On a GPU both frames keep the quads in shared memory: nothing to compare (CI runs on llvmpipe).
    if (on.stats.counters.at("epipolar_quad_texels") == 0) GTEST_SKIP() << "quad texels are for llvmpipe";
    if (c.imageStores) {
      EXPECT_EQ(on.stats.counters.at("epipolar_line_words"), 0) << "the quads must take imageStore";
    }
    expectSameFrames(on, off);
  });
}

// On llvmpipe a workgroup of the compute interpolator is one SIMD group, which runs in lockstep:
// its control barriers are left out there (LOCKSTEP, interpolate.comp.glsl's groupBarrier). The
// views and every counter must be the same to the bit as with the barriers (EPIVOL_LOCKSTEP=0),
// on forEachSwitchCase's rails. With more lanes than the SIMD width (EPIVOL_COMPUTE_LANES) a
// workgroup runs as several groups in turn and keeps its barriers, and its views must be the
// same too: at 8 lanes the barriers order nothing either way, at 16 they do. (Leaving out the
// barriers with 16 lanes fails it: the center rail drew 1895 records of 2833.)
TEST(Interpolators, LockstepDoesNotChangeTheViews) {
  forEachSwitchCase([](const SwitchCase& c, Renderer::SceneId id, const CameraRail& rail, const RenderOptions& o) {
    const auto [off, on] = switchedOffThenOn("EPIVOL_LOCKSTEP", [&] { return test::renderViews(id, rail, o); });
    EXPECT_EQ(off.stats.counters.at("epipolar_lockstep"), 0);
    // On a GPU both frames keep their barriers: nothing to compare (CI runs on llvmpipe).
    if (on.stats.counters.at("epipolar_lockstep") == 0) GTEST_SKIP() << "lockstep workgroups are llvmpipe's";
    expectSameFrames(on, off);
    const ScopedEnv lanes("EPIVOL_COMPUTE_LANES", "16");
    const test::Frame wide = test::renderViews(id, rail, o);
    EXPECT_EQ(wide.stats.counters.at("epipolar_lockstep"), 0) << "16 lanes are two SIMD groups";
    expectSameFrames(wide, off);
  });
}

// On llvmpipe, where the acquisition counted each source row's layers (single pass), only the
// rows where a layer has a sample are dispatched (ComputeInterpolator::listRows): the views and
// every counter must be the same to the bit as with every row dispatched (EPIVOL_ROW_LIST=0), on
// the atrium (deeper layers with empty rows) and the cube (rows without any sample), dual and
// center. (Listing the rows of layer k + 1 for layer k fails it.)
TEST(Interpolators, RowListsDoNotChangeTheViews) {
  for (const char* name : {"atrium", "cube"}) {
    for (Pipeline p : {Pipeline::Dual, Pipeline::Center}) {
      SCOPED_TRACE(std::string(name) + (p == Pipeline::Dual ? " dual" : " center"));
      const SceneData scene = builtinScene(name, 1);
      const auto id = renderer().makeResident(scene);
      const CameraRail rail(defaultRailFor(scene.worldBounds(), 12, 160.0 / 120.0, scene.viewHint));
      RenderOptions o = options(p, 160, 120);
      o.interpolator = Interpolator::Compute;
      o.acquisition = Acquisition::SinglePass;
      const auto [off, on] = switchedOffThenOn("EPIVOL_ROW_LIST", [&] { return test::renderViews(id, rail, o); });
      renderer().release(id);
      EXPECT_EQ(off.stats.counters.at("epipolar_row_list"), 0);
      // On a GPU every row is dispatched in both frames: nothing to compare (CI runs on llvmpipe).
      if (on.stats.counters.at("epipolar_row_list") == 0) GTEST_SKIP() << "row lists are for llvmpipe";
      EXPECT_LT(on.stats.counters.at("epipolar_rows"), on.stats.counters.at("layers") * 120) << "some rows skipped";
      for (const char* k : {"active_pixels", "epipolar_quads", "epipolar_rows", "epipolar_lacking_quads",
                            "epipolar_lacking_trimmed", "epipolar_front_quads"})
        EXPECT_EQ(on.stats.counters.at(k), off.stats.counters.at(k)) << k;
      for (size_t v = 0; v < on.views.size(); ++v) ASSERT_EQ(on.views[v].rgba, off.views[v].rgba) << "view " << v;
    }
  }
}

// With single-pass acquisition a source's layers lie in 2-D arrays, and one dispatch draws those
// from ComputeInterpolator::mergedFrom on (the first with coverage extent, else the second, after
// the first has recorded the front): each workgroup draws its rows' layers in order, so the
// views and every counter must be the same to the bit as with a dispatch a layer
// (EPIVOL_LAYER_ARRAYS=0), in fewer dispatches. The atrium at detail 2, dual and center, point
// coverage and extent, and dual with every row dispatched (EPIVOL_ROW_LIST=0, as on a GPU: each
// workgroup then finds its row's layers itself). (Drawing a row's layers from the second in the
// merged dispatch, or dropping its last, fails it.)
TEST(Interpolators, LayerArraysDoNotChangeTheViews) {
  const SceneData scene = builtinScene("atrium", 2);
  const auto id = renderer().makeResident(scene);
  for (int variant = 0; variant < 5; ++variant) {
    const Pipeline p = variant % 2 == 0 ? Pipeline::Dual : Pipeline::Center;
    const Coverage c = variant / 2 == 1 ? Coverage::Extent : Coverage::Point;
    const bool everyRow = variant == 4;
    {
      std::optional<ScopedEnv> rows;
      if (everyRow) rows.emplace("EPIVOL_ROW_LIST", "0");
      SCOPED_TRACE(std::string(p == Pipeline::Dual ? "dual" : "center") + (c == Coverage::Point ? " point" : " extent") +
                   (everyRow ? ", every row" : ""));
      const CameraRail rail(defaultRailFor(scene.worldBounds(), 12, 160.0 / 120.0, scene.viewHint));
      RenderOptions o = options(p, 160, 120);
      o.interpolator = Interpolator::Compute;
      o.acquisition = Acquisition::SinglePass;
      o.coverage = c;
      const auto [off, on] = switchedOffThenOn("EPIVOL_LAYER_ARRAYS", [&] { return test::renderViews(id, rail, o); });
      EXPECT_GE(on.stats.counters.at("layers"), 3) << "deeper layers to merge";
      EXPECT_LT(on.stats.counters.at("epipolar_dispatches"), off.stats.counters.at("epipolar_dispatches"));
      for (const char* k : {"active_pixels", "epipolar_quads", "epipolar_rows", "epipolar_lacking_quads",
                            "epipolar_lacking_trimmed", "epipolar_front_quads"})
        EXPECT_EQ(on.stats.counters.at(k), off.stats.counters.at(k)) << k;
      for (size_t v = 0; v < on.views.size(); ++v) ASSERT_EQ(on.views[v].rgba, off.views[v].rgba) << "view " << v;
    }
  }
  renderer().release(id);
}

// llvmpipe ends every loop of a workgroup once its loops have taken 65535 iterations together
// (LP_MAX_TGSI_LOOP_ITERATIONS): a row past that would silently lose what it had left to draw.
// The compute interpolator counts such workgroups and draws the layer again with each row's
// views in more workgroups: first a row a workgroup where it drew several, then the views in
// chunks, the layers of a row (drawn in one workgroup) a dispatch each before that. With
// EPIVOL_COMPUTE_LOOP_BURN=40000 each view a lane takes
// costs 40000 iterations more: on llvmpipe (8 lanes) a dual row of 16 views takes two each, one
// chunk runs out and two do not. The views must be the same to the bit as without the burn, the
// layers drawn again on llvmpipe and the chunks kept for the next frames of that size, whose
// views are the same again. (Not
// drawing again, or drawing only the first chunk's views, fails it.)
TEST(Interpolators, RowsOutOfLoopIterationsAreDrawnAgain) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  const CameraRail rail(defaultRailFor(atrium.worldBounds(), 16, 64.0 / 48.0, atrium.viewHint));
  RenderOptions o = options(Pipeline::Dual, 64, 48);
  o.interpolator = Interpolator::Compute;
  const auto plain = test::renderViews(id, rail, o);
  std::vector<test::Frame> burnt;
  {
    ScopedEnv burn("EPIVOL_COMPUTE_LOOP_BURN", "40000");
    burnt.push_back(test::renderViews(id, rail, o));
    burnt.push_back(test::renderViews(id, rail, o));
  }
  const auto after = test::renderViews(id, rail, o);  // without the burn, still in two chunks
  renderer().release(id);
  EXPECT_EQ(plain.stats.counters.at("epipolar_loop_redraws"), 0);
  EXPECT_EQ(plain.stats.counters.at("epipolar_view_chunks"), 1);
  if (plain.stats.counters.at("epipolar_loop_checked") == 1) {  // llvmpipe
    EXPECT_GT(plain.stats.counters.at("epipolar_rows_per_group"), 1);
    EXPECT_EQ(burnt[0].stats.counters.at("epipolar_rows_per_group"), 1) << "a row a workgroup first";
    EXPECT_GT(burnt[0].stats.counters.at("epipolar_loop_redraws"), 1);
    EXPECT_EQ(burnt[0].stats.counters.at("epipolar_view_chunks"), 2);
    EXPECT_EQ(burnt[1].stats.counters.at("epipolar_loop_redraws"), 0) << "the chunks are kept";
    EXPECT_EQ(burnt[1].stats.counters.at("epipolar_view_chunks"), 2);
    EXPECT_EQ(after.stats.counters.at("epipolar_view_chunks"), 2);
    // The row's layers, drawn in one workgroup, are drawn a layer a dispatch before its views are
    // split into chunks (two chunks of a row would load different layers into its row texels).
    EXPECT_EQ(plain.stats.counters.at("epipolar_layers_split"), 0);
    EXPECT_EQ(burnt[0].stats.counters.at("epipolar_layers_split"), 1);
    EXPECT_EQ(burnt[1].stats.counters.at("epipolar_layers_split"), 1);
    EXPECT_EQ(after.stats.counters.at("epipolar_layers_split"), 1);
    // A row's layers in one workgroup outrun the limit in two chunks as well: a layer a dispatch.
    EXPECT_EQ(plain.stats.counters.at("epipolar_layers_split"), 0);
    EXPECT_EQ(burnt[0].stats.counters.at("epipolar_layers_split"), 1);
    EXPECT_EQ(burnt[1].stats.counters.at("epipolar_layers_split"), 1);
    EXPECT_EQ(after.stats.counters.at("epipolar_layers_split"), 1);
  }
  for (const auto& f : burnt) {
    for (const char* k : {"active_pixels", "epipolar_quads", "epipolar_rows", "epipolar_lacking_quads"})
      EXPECT_EQ(f.stats.counters.at(k), plain.stats.counters.at(k)) << k;
    for (size_t v = 0; v < plain.views.size(); ++v) ASSERT_EQ(f.views[v].rgba, plain.views[v].rgba) << "view " << v;
  }
  for (size_t v = 0; v < plain.views.size(); ++v) ASSERT_EQ(after.views[v].rgba, plain.views[v].rgba) << "view " << v;
}

// A run the other source lacks only because some of its samples are hidden from it (not held by
// its layers) is drawn into the other source's views only between the samples around those
// (LACKING_TRIM): the parts between held pairs the other source draws itself. Against the
// reference the views must be at least as good as with whole runs (EPIVOL_LACKING_TRIM=0): mean
// PSNR and SSIM no lower beyond rounding, no view 0.05 dB worse, no more holes in any view, and
// the source views themselves (where the other source draws nothing) the same to the bit; and
// some runs must be trimmed.
// (Trimming runs to their first pixel fails it.)
TEST(Interpolators, TrimmedLackingRunsKeepTheViews) {
  const SceneData atrium = builtinScene("atrium", 2);
  const auto id = renderer().makeResident(atrium);
  const CameraRail rail(defaultRailFor(atrium.worldBounds(), 16, 192.0 / 144.0, atrium.viewHint));
  renderer().renderFrame(id, rail, options(Pipeline::Deferred, 192, 144));
  const auto reference = bench::readViews8(renderer(), rail.views());
  RenderOptions o = options(Pipeline::Dual, 192, 144);
  o.interpolator = Interpolator::Compute;
  const auto [whole, trimmed] = switchedOffThenOn("EPIVOL_LACKING_TRIM", [&] { return test::renderViews8(id, rail, o); });
  renderer().release(id);
  EXPECT_EQ(whole.stats.counters.at("epipolar_lacking_trimmed"), 0);
  EXPECT_GT(trimmed.stats.counters.at("epipolar_lacking_trimmed"), 0);
  const auto w = bench::evaluate(whole.views, reference), t = bench::evaluate(trimmed.views, reference);
  std::printf("whole runs %.4f dB %.5f, trimmed %.4f dB %.5f, %.0f runs trimmed\n", w.psnr.mean, w.ssim.mean,
              t.psnr.mean, t.ssim.mean, trimmed.stats.counters.at("epipolar_lacking_trimmed"));
  EXPECT_GE(t.psnr.mean, w.psnr.mean - 0.005);
  EXPECT_GE(t.ssim.mean, w.ssim.mean - 0.0001);
  size_t changed = 0;
  for (size_t v = 0; v < t.perView.size(); ++v) {
    EXPECT_GE(t.perView[v].q.psnr_db, w.perView[v].q.psnr_db - 0.05) << "view " << v;
    EXPECT_LE(t.perView[v].holeFraction, w.perView[v].holeFraction) << "view " << v;
    changed += trimmed.views[v].rgba != whole.views[v].rgba ? 1 : 0;
  }
  // Source 0's view and source 1's take nothing from the other source.
  EXPECT_EQ(trimmed.views.front().rgba, whole.views.front().rgba);
  EXPECT_EQ(trimmed.views.back().rgba, whole.views.back().rgba);
  EXPECT_GT(changed, 0u) << "trimming changed no view";
}

// With two sources the compute interpolator resolves each view from its nearer source and adds
// from the other only what the nearer one may lack (frustum borders, surfaces facing away,
// samples hidden along the epipolar line), and nothing at the other source's own view. Against
// the brute-force reference it must be as good as the geometry path, which draws both sources
// everywhere: mean PSNR within 0.3 dB or better, holes at most 0.1 % of pixels more in any view,
// and source views exact (>= 60 dB; measured 72-74 dB, the geometry path 46-48 at 210x280).
TEST(Interpolators, DualComputeIsAsGoodAsGeometry) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  for (bool offAxis : {false, true}) {
    RailParams p = defaultRailFor(atrium.worldBounds(), 8, 210.0 / 280.0);
    if (offAxis) p.focus = glm::length(p.target - p.center);  // zero parallax at the target
    const CameraRail rail(p);
    renderer().renderFrame(id, rail, options(Pipeline::Deferred, 210, 280));
    const auto reference = bench::readViews8(renderer(), rail.views());
    const auto g = bench::evaluate(render(id, rail, options(Pipeline::Dual, 210, 280), Interpolator::Geometry).views, reference);
    const auto c = bench::evaluate(render(id, rail, options(Pipeline::Dual, 210, 280), Interpolator::Compute).views, reference);
    SCOPED_TRACE(offAxis ? "off-axis" : "parallel");
    EXPECT_GE(c.psnr.mean, g.psnr.mean - 0.3);
    EXPECT_GE(c.ssim.mean, g.ssim.mean - 0.002);
    for (size_t v = 0; v < c.perView.size(); ++v)
      EXPECT_LE(c.perView[v].holeFraction, g.perView[v].holeFraction + 0.001) << "view " << v;
    EXPECT_GE(c.perView.front().q.psnr_db, 60.0);
    EXPECT_GE(c.perView.back().q.psnr_db, 60.0);
  }
  renderer().release(id);
}

// A sample joined to neither neighbour is one quad, from its lone left side to its lone right one:
// both halves have its depth and silhouette bias, so the views are those of the two halves drawn
// apart (EPIVOL_ISOLATED_QUADS=0). Here vertical wires about 0.7 pixels wide and 4 apart, at four
// depths, so that nearly every record is an isolated sample: measured 1348 quads for 1302
// records, 2558 with the halves apart.
TEST(Interpolators, AnIsolatedSampleIsOneQuad) {
  SceneData s;
  s.name = "wires";
  s.materials.push_back(test::flatMaterial({0.9f, 0.6f, 0.2f}));
  for (int i = 0; i < 14; ++i) test::addQuad(s, {-1.3 + 0.2 * i + 0.013 * (i % 3), 0, 0.1 * (i % 4)}, 0.035, 1.5, 0);
  const auto id = renderer().makeResident(s);
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 12, 0.6, 96.0 / 64.0, 0.5, 30));
  // Point coverage: with coverage extent these wires cover parts of two pixels a row, joined.
  RenderOptions o = options(Pipeline::Dual, 96, 64);
  o.coverage = Coverage::Point;
  const auto [apart, merged] =
      switchedOffThenOn("EPIVOL_ISOLATED_QUADS", [&] { return render(id, rail, o, Interpolator::Compute); });
  test::expectNoGlError();
  const double records = test::counter(merged.stats, "active_pixels");
  const double quads = test::counter(merged.stats, "epipolar_quads");
  std::printf("wires: %.0f records, %.0f quads, %.0f with the halves apart\n", records, quads,
              test::counter(apart.stats, "epipolar_quads"));
  EXPECT_GT(records, 200);
  EXPECT_LT(quads, 1.1 * records);
  EXPECT_GT(test::counter(apart.stats, "epipolar_quads"), 1.8 * records);
  for (size_t v = 0; v < merged.views.size(); ++v)
    EXPECT_EQ(merged.views[v].rgba, apart.views[v].rgba) << "view " << v;
  renderer().release(id);
}

// The views do not depend on the scene's units: a scene and its copy ten times larger, each on
// its own rail (the larger ten times larger), must give the same views up to float rounding. The
// depth biases are relative to depth (and the slope term is a depth), so they scale with the
// scene. Measured 69.6-93.2 dB between the two with the geometry interpolator and 88.5-90.7 with
// the compute one, bounded at 60. The compute interpolator divided its bias by the rail's reach
// as well (until ComputeInterpolator's kEdgeBias), so its silhouettes over the background moved
// with the units: 40.0 and 42.2 dB.
TEST(Interpolators, ViewsDoNotDependOnTheScenesUnits) {
  constexpr double kScale = 10.0;
  for (const char* name : {"highlights", "pickets"}) {
    const SceneData scene = builtinScene(name, 0);
    SceneData large = scene;
    const glm::dmat4 scale = glm::scale(glm::dmat4(1.0), glm::dvec3(kScale));
    for (Instance& i : large.instances) i.world = scale * i.world;
    const auto id = renderer().makeResident(scene), largeId = renderer().makeResident(large);
    const RailParams p = defaultRailFor(scene.worldBounds(), 12, 120.0 / 90.0, scene.viewHint);
    RailParams q = p;
    q.center *= kScale;
    q.target *= kScale;
    q.baseline *= kScale;
    q.nearPlane *= kScale;
    q.farPlane *= kScale;
    if (q.focus) *q.focus *= kScale;
    for (Interpolator i : {Interpolator::Geometry, Interpolator::Compute}) {
      RenderOptions o = options(Pipeline::Dual, 120, 90);
      o.coverage = Coverage::Point;  // the geometry interpolator has no coverage extent
      const Frame8 a = render(id, CameraRail(p), o, i), b = render(largeId, CameraRail(q), o, i);
      const auto d = bench::evaluate(b.views, a.views);
      SCOPED_TRACE(std::string(name) + (i == Interpolator::Compute ? ", compute" : ", geometry"));
      EXPECT_GE(d.psnr.mean, 60.0);
    }
    renderer().release(id);
    renderer().release(largeId);
  }
}

}  // namespace
