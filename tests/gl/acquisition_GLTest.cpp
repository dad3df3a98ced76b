// Single-pass acquisition (fragment lists + resolve) against depth peeling on llvmpipe. Both
// shade with the same GLSL (shaders/source_sample.glsl) and form layers with the same depth
// offset (shaders/depth_offset.glsl); the resolve picks, per layer, the fragment that peeling's
// depth test would keep (least window depth, first drawn on ties), so layers and hence every
// interpolated view are expected bit-identical, not merely close.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <vector>
#include <string>

#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

using test::counter;
using test::Difference;
using test::difference;
using test::Frame;
using test::expectNoGlError;
Frame render(Renderer::SceneId id, const CameraRail& rail, const RenderOptions& opt) {
  return test::renderViews(id, rail, opt);
}

RailParams atriumRail(int views, double aspect) {
  return defaultRailFor(builtinScene("atrium", 0).worldBounds(), views, aspect);
}

// Three fronto-parallel squares, nearest first (one material, so drawn in this order: no
// overdraw passes peeling's depth test and its sample counts equal non-empty pixels), 2 units
// apart: more than the extended depth offset at this distance and rail (delta about 1), so
// the small square's pixels have exactly three layers, the middle one's two, the rest one.
SceneData nestedSquares() {
  SceneData s;
  s.name = "nested";
  s.materials.push_back(test::flatMaterial({0.8f, 0.5f, 0.3f}));
  test::addQuad(s, {0.2, 0.1, 1.0}, 0.5, 0.4);
  test::addQuad(s, {0.0, 0.0, -1.0}, 1.2, 1.0);
  test::addQuad(s, {0.0, 0.0, -3.0}, 4.0, 3.0);
  return s;
}

// Acquisition must not change a single output value: atrium (railings, stairs, columns: several
// layers once the rail is 3x the default, whose extended depth offset leaves one or two at this
// size), both source sets, with and without specular and the extended depth offset. Dual's
// sources do not ask each other's layers here (single pass keeps both, peeling cannot): that
// changes what is interpolated, not the layers (Dual.AskingTheNeighbour* tests it).
TEST(SinglePassAcquisition, ViewsEqualPeeling) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(8, 64.0 / 48.0);
  p.baseline *= 3;
  const CameraRail rail(p);
  for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual})
    for (bool specular : {false, true})
      for (bool depthOffset : {true, false}) {
        RenderOptions opt;
        opt.pipeline = pipe;
        opt.width = 64;
        opt.height = 48;
        opt.specular = specular;
        opt.depthOffset = depthOffset;
        opt.layerReduction = false;
        opt.askNeighbour = false;
        opt.acquisition = Acquisition::Peel;
        const Frame peel = render(id, rail, opt);
        opt.acquisition = Acquisition::SinglePass;
        const Frame single = render(id, rail, opt);
        expectNoGlError();
        const std::string what = std::string(pipelineName(pipe)) + (specular ? " specular" : "") +
                                 (depthOffset ? "" : " no depth offset");
        const Difference d = difference(peel, single);
        EXPECT_EQ(d.pixels, 0) << what << ": max |difference| " << d.maxAbs;
        // Single pass counts each row's layers, so the interpolator skips the rows where a
        // deeper layer is empty; peeling knows no such counts and runs every row.
        EXPECT_LT(counter(single.stats, "epipolar_rows"), counter(peel.stats, "epipolar_rows")) << what;
        EXPECT_EQ(counter(peel.stats, "epipolar_rows"),
                  48.0 * counter(peel.stats, "layers")) << what;
        const int sources = pipe == Pipeline::Dual ? 2 : 1;
        for (int s = 0; s < sources; ++s) {
          const std::string ls = "layers_source" + std::to_string(s);
          EXPECT_EQ(counter(peel.stats, ls), counter(single.stats, ls)) << what;
          EXPECT_GE(counter(single.stats, ls), 2) << what;
        }
        EXPECT_EQ(counter(peel.stats, "active_pixels"), counter(single.stats, "active_pixels")) << what;
        EXPECT_EQ(counter(single.stats, "acquisition_fallbacks"), 0) << what;
        // The probe recognised the framebuffer's half rounding (llvmpipe: toward zero).
        EXPECT_GE(counter(single.stats, "acquisition_half_rounding"), 0) << what;
        EXPECT_GT(single.stats.memoryBytes.at("fragment_nodes"), 0u);
      }
  renderer().release(id);
}

// On a scene with known layers the exact non-empty counts of single pass equal peeling's
// occlusion-query counts layer by layer (no overdraw, see nestedSquares), and both find the
// three layers; the layer past the last is empty for peeling and never formed by single pass.
TEST(SinglePassAcquisition, LayerPixelsMatchOcclusionQueries) {
  const auto id = renderer().makeResident(nestedSquares());
  const CameraRail rail(test::testRail({0, 0, 8}, {0, 0, 0}, 8, 2.0, 64.0 / 48.0, 1, 30));
  for (bool depthOffset : {true, false}) {
    RenderOptions opt;
    opt.pipeline = Pipeline::Dual;
    opt.width = 64;
    opt.height = 48;
    opt.depthOffset = depthOffset;
    opt.layerReduction = false;
    opt.acquisition = Acquisition::Peel;
    const Frame peel = render(id, rail, opt);
    opt.acquisition = Acquisition::SinglePass;
    const Frame single = render(id, rail, opt);
    expectNoGlError();
    for (int s = 0; s < 2; ++s) {
      const std::string src = "source" + std::to_string(s);
      EXPECT_EQ(counter(single.stats, "layers_" + src), 3);
      EXPECT_EQ(counter(peel.stats, "layers_" + src), 3);
      for (int k = 0; k < 3; ++k) {
        const std::string l = src + "_layer" + std::to_string(k);
        EXPECT_EQ(counter(single.stats, l + "_pixels"), counter(peel.stats, l + "_samples")) << l;
        EXPECT_GT(counter(single.stats, l + "_pixels"), 0) << l;
      }
      EXPECT_EQ(counter(peel.stats, src + "_layer3_samples"), 0);
      EXPECT_EQ(single.stats.counters.count(src + "_layer3_pixels"), 0u);
      // Layer k's pixels are those of the k-th square from the back, smaller in turn.
      EXPECT_GT(counter(single.stats, src + "_layer0_pixels"), counter(single.stats, src + "_layer1_pixels"));
      EXPECT_GT(counter(single.stats, src + "_layer1_pixels"), counter(single.stats, src + "_layer2_pixels"));
      // Three squares, each drawn whole: the lists hold every fragment.
      EXPECT_EQ(counter(single.stats, "fragments_" + src),
                counter(single.stats, src + "_layer0_pixels") + counter(single.stats, src + "_layer1_pixels") +
                    counter(single.stats, src + "_layer2_pixels"));
    }
    EXPECT_EQ(difference(peel, single).pixels, 0);
  }
  renderer().release(id);
}

// A budget too small for the fragments of one source: the overflow is detected, every source
// falls back to depth peeling for the frame, the counters say so, and the views are peeling's.
TEST(SinglePassAcquisition, OverBudgetFallsBackToPeeling) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  const CameraRail rail(atriumRail(8, 64.0 / 48.0));
  RenderOptions opt;
  opt.pipeline = Pipeline::Dual;
  opt.width = 64;
  opt.height = 48;
  opt.layerReduction = false;
  opt.acquisition = Acquisition::Peel;
  const Frame peel = render(id, rail, opt);
  opt.acquisition = Acquisition::SinglePass;
  opt.fragmentBudget = 4096;  // 146 nodes for 3072 pixels
  for (int frame = 0; frame < 2; ++frame) {
    const Frame single = render(id, rail, opt);
    expectNoGlError();
    EXPECT_EQ(counter(single.stats, "acquisition_overflows"), 2);
    EXPECT_EQ(counter(single.stats, "acquisition_fallbacks"), 2);
    EXPECT_EQ(counter(single.stats, "acquisition_regrows"), 0);
    EXPECT_LE(single.stats.memoryBytes.at("fragment_nodes"), 4096u);
    EXPECT_EQ(difference(peel, single).pixels, 0);
    EXPECT_EQ(counter(single.stats, "layers_source0"), counter(peel.stats, "layers_source0"));
  }
  renderer().release(id);
}

// Twelve full-view planes: 12 fragments per pixel, three times the first frame's guess (4 per
// pixel), so the first frame overflows and re-renders with a buffer that fits (within budget),
// and the arrays grow past their first 4 layers; layers stop at max layers (10) exactly as
// peeling stops. The next frame fits at once.
TEST(SinglePassAcquisition, GrowsWithinBudgetAndTruncatesToMaxLayers) {
  SceneData s;
  s.name = "planes";
  s.materials.push_back(test::flatMaterial({0.4f, 0.6f, 0.8f}));
  for (int i = 0; i < 12; ++i) test::addQuad(s, {0, 0, -0.5 * i}, 30, 30);
  const auto id = renderer().makeResident(s);
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 0.5, 64.0 / 48.0, 1, 40));
  RenderOptions opt;
  opt.pipeline = Pipeline::Center;
  opt.width = 64;
  opt.height = 48;
  opt.depthOffset = false;  // every plane is a layer
  opt.layerReduction = false;
  opt.acquisition = Acquisition::Peel;
  const Frame peel = render(id, rail, opt);
  EXPECT_EQ(counter(peel.stats, "layers_source0"), 10);
  opt.acquisition = Acquisition::SinglePass;
  const Frame first = render(id, rail, opt);
  expectNoGlError();
  EXPECT_EQ(counter(first.stats, "acquisition_overflows"), 1);
  EXPECT_EQ(counter(first.stats, "acquisition_regrows"), 1);
  EXPECT_EQ(counter(first.stats, "acquisition_fallbacks"), 0);
  EXPECT_EQ(counter(first.stats, "acquisition_layer_regrows"), 1);
  EXPECT_EQ(counter(first.stats, "fragments_source0"), 12.0 * 64 * 48);
  EXPECT_EQ(counter(first.stats, "layers_source0"), 10);
  EXPECT_EQ(difference(peel, first).pixels, 0);
  const Frame second = render(id, rail, opt);
  expectNoGlError();
  EXPECT_EQ(counter(second.stats, "acquisition_overflows"), 0);
  EXPECT_EQ(counter(second.stats, "acquisition_layer_regrows"), 0);
  EXPECT_GE(second.stats.memoryBytes.at("fragment_nodes"), 12u * 64 * 48 * 28);
  EXPECT_EQ(difference(peel, second).pixels, 0);
  renderer().release(id);
}

// Dynamic layer reduction stays with peeling (its plan from last frame's queries); single pass
// needs none, as every layer's count is exact once a source is resolved. From the second frame
// of an unchanged request both give the same views (dual's sources not asking each other's
// layers, as above).
TEST(SinglePassAcquisition, LayerReductionFramesEqualPeeling) {
  const auto id = renderer().makeResident(builtinScene("atrium", 0));
  RailParams p = atriumRail(8, 64.0 / 48.0);
  p.baseline *= 3;
  const CameraRail rail(p);
  RenderOptions opt;
  opt.pipeline = Pipeline::Dual;
  opt.width = 64;
  opt.height = 48;
  opt.askNeighbour = false;
  opt.acquisition = Acquisition::Peel;
  render(id, rail, opt);
  const Frame peel = render(id, rail, opt);
  EXPECT_EQ(counter(peel.stats, "layer_reduction"), 1);
  opt.acquisition = Acquisition::SinglePass;
  render(id, rail, opt);
  const Frame single = render(id, rail, opt);
  expectNoGlError();
  EXPECT_EQ(counter(single.stats, "layer_reduction"), 0);
  EXPECT_EQ(counter(single.stats, "layers"), counter(peel.stats, "layers"));
  EXPECT_EQ(difference(peel, single).pixels, 0);
  renderer().release(id);
}

// Auto: single pass, except after a frame of the same request whose sources had one layer each.
TEST(SinglePassAcquisition, AutoPeelsOnlyOneLayerScenes) {
  EXPECT_EQ(resolveAcquisition(Acquisition::Auto, 0), Acquisition::SinglePass);
  EXPECT_EQ(resolveAcquisition(Acquisition::Auto, 1), Acquisition::Peel);
  EXPECT_EQ(resolveAcquisition(Acquisition::Auto, 2), Acquisition::SinglePass);
  EXPECT_EQ(resolveAcquisition(Acquisition::Peel, 5), Acquisition::Peel);
  EXPECT_EQ(resolveAcquisition(Acquisition::SinglePass, 1), Acquisition::SinglePass);
  RenderOptions opt;
  opt.pipeline = Pipeline::Dual;
  opt.width = 64;
  opt.height = 48;
  ASSERT_EQ(opt.acquisition, Acquisition::Auto);
  const CameraRail rail(test::testRail({0, 0, 8}, {0, 0, 0}, 8, 2.0, 64.0 / 48.0, 1, 30));
  const auto layered = renderer().makeResident(nestedSquares());  // three layers
  for (int frame = 0; frame < 2; ++frame)
    EXPECT_EQ(counter(render(layered, rail, opt).stats, "acquisition_single_pass"), 1) << frame;
  renderer().release(layered);
  SceneData flat;  // one square: one layer per source
  flat.name = "flat";
  flat.materials.push_back(test::flatMaterial({0.8f, 0.5f, 0.3f}));
  test::addQuad(flat, {0.0, 0.0, -3.0}, 4.0, 3.0);
  const auto one = renderer().makeResident(flat);
  EXPECT_EQ(counter(render(one, rail, opt).stats, "acquisition_single_pass"), 1) << "nothing known yet";
  EXPECT_EQ(counter(render(one, rail, opt).stats, "acquisition_single_pass"), 0) << "one layer last frame";
  EXPECT_EQ(counter(render(one, rail, opt).stats, "acquisition_single_pass"), 0);
  renderer().release(one);
  expectNoGlError();
}

TEST(SinglePassAcquisition, NamesParse) {
  EXPECT_EQ(parseAcquisition("auto"), Acquisition::Auto);
  EXPECT_EQ(parseAcquisition("peel"), Acquisition::Peel);
  EXPECT_EQ(parseAcquisition("single-pass"), Acquisition::SinglePass);
  EXPECT_FALSE(parseAcquisition("kbuffer").has_value());
  for (const auto& n : acquisitionNames()) EXPECT_EQ(acquisitionName(*parseAcquisition(n)), n);
}

}  // namespace

// Sample culling (ResidentScene::cullToSamples, shaders/sample_cull.comp.glsl) leaves out of the
// source passes the triangles that cannot cover a pixel centre of any of the frame's source
// views. The rasterizer would draw nothing of them, so every view must be the same to the bit as
// without it (EPIVOL_SAMPLE_CULL=0), and on a dense mesh most triangles must go: atrium at
// detail 3 (92k triangles a draw of 64x48 pixels) with single pass and peeling, the geometry
// interpolator, an off-axis rail, the centre and hierarchical source sets; a rail inside the
// atrium (corners behind the camera and triangles across its eye plane, left to the clipper);
// the cube's single-sided faces, half of them facing away (the face behind the front one covers
// the same pixel centres: only the back-face test leaves it out, so at most a quarter is kept). With coverage extent (and resolve
// shading, which takes it) the sweep's selection leaves out the triangles it does not sweep
// that cover no pixel centre, and keeps every one it sweeps.
TEST(SampleCulling, ViewsAreUnchangedAndDenseMeshesShrink) {
  struct Case {
    const char* name;
    const char* scene;
    int detail;
    Pipeline pipeline;
    Acquisition acquisition;
    Interpolator interpolator;
    bool offAxis, inside;
    double mostKept;  // of the triangles (with coverage extent: of those not swept), at most this fraction is kept
    Coverage coverage = Coverage::Point;
    Shading shading = Shading::Source;
  };
  const std::vector<Case> cases = {Case{"dual single pass", "atrium", 3, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Compute, false, false, 0.1},
                        Case{"dual peeling", "atrium", 3, Pipeline::Dual, Acquisition::Peel, Interpolator::Compute, false, false, 0.1},
                        Case{"dual geometry", "atrium", 3, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Geometry, false, false, 0.1},
                        Case{"dual off-axis", "atrium", 3, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Compute, true, false, 0.1},
                        Case{"center", "atrium", 3, Pipeline::Center, Acquisition::SinglePass, Interpolator::Compute, false, false, 0.1},
                        Case{"hierarchical", "atrium", 3, Pipeline::Hierarchical, Acquisition::Peel, Interpolator::Compute, false, false, 0.1},
                        Case{"inside", "atrium", 2, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Compute, false, true, 0.5},
                        Case{"cube", "cube", 4, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Compute, false, false, 0.25},
                        Case{"extent", "atrium", 3, Pipeline::Dual, Acquisition::SinglePass, Interpolator::Compute, false, false, 0.2, Coverage::Extent},
                        Case{"resolve", "atrium", 3, Pipeline::Dual, Acquisition::Peel, Interpolator::Compute, true, false, 0.2, Coverage::Auto, Shading::Resolve}};
  // Each scene is built and made resident once (atrium at detail 3 takes seconds).
  std::map<std::pair<std::string, int>, std::pair<SceneData, Renderer::SceneId>> resident;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    auto it = resident.find({c.scene, c.detail});
    if (it == resident.end()) {
      SceneData built = builtinScene(c.scene, c.detail);
      const auto sceneId = renderer().makeResident(built);
      it = resident.emplace(std::pair<std::string, int>{c.scene, c.detail}, std::pair{std::move(built), sceneId}).first;
    }
    const SceneData& scene = it->second.first;
    const auto id = it->second.second;
    RailParams p = defaultRailFor(scene.worldBounds(), 8, 64.0 / 48.0, scene.viewHint);
    if (c.offAxis) p.focus = glm::length(p.target - p.center);
    if (c.inside) {  // between the columns, looking across the atrium floor
      p.center = {0.0, 1.2, 1.0};
      p.target = {0.0, 1.0, -3.0};
      p.nearPlane = 0.05;
      p.fovDeg = 70.0;
    }
    const CameraRail rail(p);
    RenderOptions o;
    o.pipeline = c.pipeline;
    o.width = 64;
    o.height = 48;
    o.acquisition = c.acquisition;
    o.interpolator = c.interpolator;
    o.coverage = c.coverage;
    o.shading = c.shading;
    setenv("EPIVOL_SAMPLE_CULL", "0", 1);
    const Frame off = render(id, rail, o);
    unsetenv("EPIVOL_SAMPLE_CULL");
    const Frame on = render(id, rail, o);
    expectNoGlError();
    EXPECT_EQ(off.stats.counters.count("sample_cull"), 0u);
    EXPECT_EQ(off.stats.counters.count("sample_cull_kept"), 0u);
    EXPECT_EQ(counter(on.stats, "sample_cull"), 1);
    if (c.coverage == Coverage::Point) {
      const double all = counter(on.stats, "sample_cull_triangles"), kept = counter(on.stats, "sample_cull_kept");
      EXPECT_EQ(all, static_cast<double>(scene.triangleCount()));
      EXPECT_GT(kept, 0.0);
      EXPECT_LE(kept, c.mostKept * all);
    } else {
      EXPECT_EQ(counter(on.stats, "coverage_extent"), 1);
      EXPECT_EQ(counter(on.stats, "coverage_swept_triangles"), counter(off.stats, "coverage_swept_triangles"));
      const double all = counter(off.stats, "coverage_plain_triangles"), kept = counter(on.stats, "coverage_plain_triangles");
      EXPECT_GT(kept, 0.0);
      EXPECT_LE(kept, c.mostKept * all);
    }
    const Difference d = difference(off, on);
    EXPECT_EQ(d.pixels, 0) << "max |difference| " << d.maxAbs;
    // The same to the bit, NaNs too.
    for (size_t v = 0; v < on.views.size(); ++v)
      EXPECT_EQ(std::memcmp(on.views[v].rgba.data(), off.views[v].rgba.data(), on.views[v].rgba.size() * sizeof(float)), 0)
          << "view " << v;
  }
  for (const auto& [key, r] : resident) renderer().release(r.second);
}
