// Coverage extent (--coverage extent; auto takes it for thin and alpha-masked geometry): thin
// geometry and silhouettes swept along the row in the sources, each sample's extent within its
// pixel kept, lone sides spanning exactly it. Checked against the brute-force reference on sub-pixel combs and needles,
// open edges, contours of closed solids and alpha-masked cards.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "Evaluation.h"
#include "epivol/Error.h"
#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

RenderOptions options(Pipeline p, int w, int h, Coverage c) {
  RenderOptions o;
  o.pipeline = p;
  o.width = w;
  o.height = h;
  o.coverage = c;
  return o;
}

int differingViews(const std::vector<Image8>& a, const std::vector<Image8>& b) {
  int n = 0;
  for (size_t v = 0; v < a.size() && v < b.size(); ++v) n += a[v].rgba != b[v].rgba;
  return n + static_cast<int>(std::max(a.size(), b.size()) - std::min(a.size(), b.size()));
}

// A scene's views at 96x64 with point coverage and with the extent, each against the
// brute-force reference (deferred), and with the extent acquired by peeling.
struct PointAndExtent {
  // `estimated`: extent, single pass, its sources not asking each other's layers (what peeling
  // must equal: both acquisitions form the same layers).
  test::Frame8 point, extent, peeled, estimated;
  bench::QualityReport qp, qe;  // point's and extent's quality against the reference
};
PointAndExtent againstReference(Renderer::SceneId id, const CameraRail& rail, Shading shading = Shading::Source) {
  PointAndExtent r;
  const auto ref = test::renderViews8(id, rail, options(Pipeline::Deferred, 96, 64, Coverage::Auto));
  const auto dual = [&](Coverage c) {
    auto o = options(Pipeline::Dual, 96, 64, c);
    o.shading = shading;
    return o;
  };
  r.point = test::renderViews8(id, rail, dual(Coverage::Point));
  r.extent = test::renderViews8(id, rail, dual(Coverage::Extent));
  auto peelOptions = dual(Coverage::Extent);
  peelOptions.acquisition = Acquisition::Peel;
  r.peeled = test::renderViews8(id, rail, peelOptions);
  auto estimatedOptions = dual(Coverage::Extent);
  estimatedOptions.askNeighbour = false;
  r.estimated = test::renderViews8(id, rail, estimatedOptions);
  test::expectNoGlError();
  r.qp = bench::evaluate(r.point.views, ref.views);
  r.qe = bench::evaluate(r.extent.views, ref.views);
  return r;
}

// Prints `name`'s middle views and holes, point -> extent, and checks that the extent gains at
// least `gain` dB in the middle views, leaves at most `holes` of point's holes and keeps the
// source views exact.
void expectPlaced(const char* name, const PointAndExtent& r, double gain, double holes) {
  std::printf("%s: middle %.2f -> %.2f dB, holes %.4f -> %.4f\n", name, test::middlePsnr(r.qp),
              test::middlePsnr(r.qe), r.qp.holes.mean, r.qe.holes.mean);
  EXPECT_GE(test::middlePsnr(r.qe), test::middlePsnr(r.qp) + gain);
  EXPECT_LE(r.qe.holes.mean, holes * r.qp.holes.mean);
  EXPECT_GE(r.qe.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(r.qe.perView.back().q.psnr_db, 45.0);
}

// A card with `texture` and an alpha mask (cut-off 0.5), centred at `center`, before a wall.
SceneData alphaCard(const char* name, Texture texture, const glm::dvec3& center, double halfW,
                    double halfH) {
  SceneData s;
  s.name = name;
  s.materials.push_back(test::flatMaterial({0.8f, 0.8f, 0.8f}));
  Material card = test::flatMaterial({1.0f, 1.0f, 1.0f});
  card.alphaMode = AlphaMode::Mask;
  card.alphaCutoff = 0.5f;
  card.baseColorTexture = 0;
  s.materials.push_back(card);
  s.textures.push_back(std::move(texture));
  test::addQuad(s, {0, 0, -2}, 4, 3, 0);
  test::addQuad(s, center, halfW, halfH, 1);
  return s;
}

// The comb on 8 and 16 views: with point coverage a strip a source's pixel centre hits shows in
// every middle view and one it misses in none, and the wall's own edges land up to half a pixel
// off (middle views 16.6 and 17.9 dB measured, from their mean squared error); with the extent
// each strip shows in the views whose pixel centres fall on it and the wall's open edges land
// where they are: 28.3 and 28.9 dB (views from 24.3 dB to exact). Issue 9's target is 25 dB.
// The source views stay exact.
TEST(Coverage, SubPixelCombMiddleViews) {
  const auto id = renderer().makeResident(test::subPixelComb());
  for (int views : {8, 16}) {
    const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, views, 1.0, 96.0 / 64.0, 1, 20));
    const auto [point, extent, peeled, estimated, qp, qe] = againstReference(id, rail);
    EXPECT_EQ(extent.stats.counters.at("coverage_extent"), 1);
    EXPECT_EQ(point.stats.counters.at("coverage_extent"), 0);
    EXPECT_EQ(extent.stats.counters.at("acquisition_single_pass"), 1);
    EXPECT_EQ(peeled.stats.counters.at("acquisition_single_pass"), 0);
    EXPECT_GE(test::middlePsnr(qe), 25.0) << views << " views; point: " << test::middlePsnr(qp);
    EXPECT_LT(test::middlePsnr(qp), 25.0) << views << " views: the comb no longer tests the extent";
    EXPECT_GE(qe.perView.front().q.psnr_db, 45.0);
    EXPECT_GE(qe.perView.back().q.psnr_db, 45.0);
    // Both acquisitions form the same layers from the same fragments.
    EXPECT_EQ(differingViews(peeled.views, estimated.views), 0) << views << " views";
  }
  renderer().release(id);
}

// The comb's strips cut into `columns` across their width and 6 along (as procedural scenes and
// subdivided meshes cut faces): each column's needles are the strip's, and their extent is the
// strip's between its two sides (ThinGeometry.h, thinStrips), so the comb interpolates as the
// uncut one does. Measured (middle views, 8 views at 96x64; point coverage 16.42 dB): 27.86 dB
// in one, two and three columns; before (a column's needle without a side of the strip was not
// thin, and each kept its own chord) 20.77 in two and 19.29 in three; with the strip lines but
// without the middle columns' needles, 19.70 and 18.87.
SceneData cutComb(int columns) {
  SceneData s;
  s.name = "cut comb";
  s.materials.push_back(test::flatMaterial({0.9f, 0.9f, 0.9f}));
  s.materials.push_back(test::flatMaterial({0.9f, 0.3f, 0.1f}));
  test::addQuad(s, {0, 0, -2}, 4, 3, 0);
  Primitive p;
  p.material = 1;
  constexpr int kRows = 6;
  for (int i = 0; i < 40; ++i) {
    const float x0 = -2.008f + 0.1f * static_cast<float>(i), z = 0.2f * static_cast<float>(i % 5);
    const auto base = static_cast<std::uint32_t>(p.vertices.size());
    for (int r = 0; r <= kRows; ++r)
      for (int c = 0; c <= columns; ++c)
        p.vertices.push_back({{x0 + 0.016f * static_cast<float>(c) / static_cast<float>(columns),
                               -1.5f + 3.0f * static_cast<float>(r) / kRows, z},
                              {0, 0, 1}, {0, 0}});
    const auto at = [&](int c, int r) { return base + static_cast<std::uint32_t>(r * (columns + 1) + c); };
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < columns; ++c)
        p.indices.insert(p.indices.end(), {at(c, r), at(c + 1, r), at(c + 1, r + 1), at(c, r), at(c + 1, r + 1), at(c, r + 1)});
  }
  p.boundsMin = {-2.1f, -1.5f, 0.0f};
  p.boundsMax = {2.0f, 1.5f, 0.8f};
  s.primitives.push_back(std::move(p));
  Instance inst;
  inst.primitive = 1;
  s.instances.push_back(inst);
  return s;
}

TEST(Coverage, StripsCutIntoColumns) {
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  double whole = 0;
  for (int columns : {1, 2, 3}) {
    const auto id = renderer().makeResident(cutComb(columns));
    const auto [point, extent, peeled, estimated, qp, qe] = againstReference(id, rail);
    std::printf("comb in %d columns: middle %.2f -> %.2f dB\n", columns, test::middlePsnr(qp), test::middlePsnr(qe));
    if (columns == 1) whole = test::middlePsnr(qe);
    EXPECT_GE(test::middlePsnr(qe), whole - 0.5) << columns << " columns";
    EXPECT_GE(qe.perView.front().q.psnr_db, 45.0);
    EXPECT_GE(qe.perView.back().q.psnr_db, 45.0);
    EXPECT_EQ(differingViews(peeled.views, estimated.views), 0) << columns << " columns";
    renderer().release(id);
  }
}

// One strip at a time, across widths from a sixth to four fifths of a pixel and sub-pixel
// offsets, on three views (the middle one interpolated): every view matches the reference
// (measured exact, infinite PSNR), where point coverage misses the strips' middle view.
TEST(Coverage, LoneStripsMatchEveryView) {
  for (double halfWidth : {0.004, 0.008, 0.012, 0.016}) {
    SceneData s;
    s.name = "strips";
    s.materials.push_back(test::flatMaterial({0.9f, 0.9f, 0.9f}));
    s.materials.push_back(test::flatMaterial({0.9f, 0.3f, 0.1f}));
    test::addQuad(s, {0, 0, -2}, 4, 3, 0);
    for (int i = 0; i < 10; ++i) test::addQuad(s, {-1.0 + 0.2037 * i, 0, 0.5}, halfWidth, 1.5, 1);
    const auto id = renderer().makeResident(s);
    const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 3, 1.0, 96.0 / 64.0, 1, 20));
    const auto ref = test::renderViews8(id, rail, options(Pipeline::Deferred, 96, 64, Coverage::Auto));
    const auto extent = test::renderViews8(id, rail, options(Pipeline::Dual, 96, 64, Coverage::Extent));
    const auto q = bench::evaluate(extent.views, ref.views);
    for (size_t v = 0; v < q.perView.size(); ++v)
      EXPECT_GE(q.perView[v].q.psnr_db, 45.0) << "half width " << halfWidth << ", view " << v;
    renderer().release(id);
  }
}

// Needles: single thin triangles (no second half to complete them) at many angles before a sky
// of nothing, the foliage case. The reference covers a needle's pixels only where their centres
// fall on it; point-sampled sources miss the needles their centres miss, and those leave holes
// (63 % of the covered pixels measured, 22.1 dB). With the extent a needle's chord is its own
// (its longest edge is open: no other half to complete it across): 6.6 % holes, 32.5 dB.
TEST(Coverage, NeedlesLeaveFewerHoles) {
  SceneData s;
  s.name = "needles";
  s.materials.push_back(test::flatMaterial({0.2f, 0.6f, 0.2f}));
  Primitive p;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 60; ++i) {
    const glm::vec3 c(1.6f * u(rng), 1.0f * u(rng), 0.5f * u(rng));
    const float a = 1.2f * u(rng);  // radians from vertical
    const glm::vec3 along(std::sin(a), std::cos(a), 0), across(std::cos(a), -std::sin(a), 0);
    const auto base = static_cast<std::uint32_t>(p.vertices.size());
    const float len = 0.4f, width = 0.01f;
    p.vertices.push_back({c - along * len - across * width, {0, 0, 1}, {0, 0}});
    p.vertices.push_back({c - along * len + across * width, {0, 0, 1}, {1, 0}});
    p.vertices.push_back({c + along * len, {0, 0, 1}, {0.5f, 1}});
    p.indices.insert(p.indices.end(), {base, base + 1, base + 2});
  }
  p.boundsMin = {-2.2f, -1.6f, -0.6f};
  p.boundsMax = {2.2f, 1.6f, 0.6f};
  s.primitives.push_back(std::move(p));
  s.instances.push_back(Instance{});
  s.instances.back().primitive = 0;
  const auto id = renderer().makeResident(s);
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 12, 1.0, 96.0 / 64.0, 1, 20));
  const auto [point, extent, peeled, estimated, qp, qe] = againstReference(id, rail);
  std::printf("needles: holes %.4f -> %.4f, PSNR %.2f -> %.2f dB, middle %.2f -> %.2f\n", qp.holes.mean,
              qe.holes.mean, qp.psnr.mean, qe.psnr.mean, test::middlePsnr(qp), test::middlePsnr(qe));
  EXPECT_LT(qe.holes.mean, 0.5 * qp.holes.mean);
  EXPECT_GT(test::middlePsnr(qe), test::middlePsnr(qp) + 6.0);
  EXPECT_GE(qe.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(qe.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// Closed boxes at three depths before a wall: nothing is thin and no edge is open, but where a
// box turns away from the camera its silhouette is a contour (the faces across the edge lie on
// one side of it on screen), which the sweep finds from each triangle's adjacency and treats as
// an open edge. Each silhouette lands where it is, so the middle views come closer to the
// reference than with point coverage (measured: middle views 25.6 -> 38.7 dB, holes 1.6 % ->
// 0.01 % of the covered pixels; without the adjacency they were point's, bit for bit); the
// source views stay exact.
SceneData boxes() {
  SceneData s;
  s.name = "boxes";
  s.materials.push_back(test::flatMaterial({0.8f, 0.7f, 0.6f}));
  s.materials.push_back(test::flatMaterial({0.2f, 0.4f, 0.8f}));
  test::addBox(s, {0, 0, -2.2}, {2, 1.5, 0.2}, 0);
  test::addBox(s, {-0.8, 0, 0}, {0.4, 0.6, 0.2}, 1);
  test::addBox(s, {0.9, 0.2, 0.6}, {0.3, 0.3, 0.3}, 1);
  test::addBox(s, {0.1, -0.5, 1.0}, {0.2, 0.5, 0.1}, 0);
  return s;
}

TEST(Coverage, ContoursPlaceSilhouettes) {
  const auto id = renderer().makeResident(boxes());
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent r = againstReference(id, rail);
  expectPlaced("boxes", r, 10.0, 0.1);
  EXPECT_EQ(r.point.stats.counters.at("layers_source0"), r.extent.stats.counters.at("layers_source0"));
  EXPECT_EQ(differingViews(r.peeled.views, r.estimated.views), 0);
  // Only the contours' triangles go through the sweep: of a box's twelve, those beside its
  // silhouette from the source camera.
  const double swept = r.extent.stats.counters.at("coverage_swept_triangles");
  EXPECT_GT(swept, 0);
  EXPECT_LT(swept, r.extent.stats.counters.at("coverage_sweepable_triangles"));
  renderer().release(id);
}

// The selection follows the scene's pose: a box turned after a frame has other contours, and
// the next frame is the one a scene made resident in that pose renders.
TEST(Coverage, SelectionFollowsThePose) {
  SceneData s = boxes();
  const auto id = renderer().makeResident(s);
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const auto o = options(Pipeline::Dual, 96, 64, Coverage::Extent);
  test::renderViews8(id, rail, o);
  std::vector<glm::dmat4> worlds;
  for (const auto& inst : s.instances) worlds.push_back(inst.world);
  worlds[2] = glm::rotate(worlds[2], 0.6, glm::dvec3(0.3, 1.0, 0.2));
  renderer().setInstanceTransforms(id, worlds);
  const auto moved = test::renderViews8(id, rail, o);
  for (size_t i = 0; i < worlds.size(); ++i) s.instances[i].world = worlds[i];
  const auto freshId = renderer().makeResident(s);
  const auto fresh = test::renderViews8(freshId, rail, o);
  EXPECT_EQ(differingViews(moved.views, fresh.views), 0);
  test::expectNoGlError();
  renderer().release(freshId);
  renderer().release(id);
}

// Panels (single quads: their edges are open) at three depths before a wall: each silhouette
// that moves across a middle view lands where the surface ends, not half a pixel from the
// sample's centre, so the middle views come closer to the reference; the source views stay exact.

// A texture `width` texels wide and 4 high of colour `rgb`, the alpha of column x alphaOf(x).
template <class AlphaOf>
Texture columns(const char* name, int width, std::array<std::uint8_t, 3> rgb, AlphaOf alphaOf) {
  Texture t;
  t.name = name;
  t.width = width;
  t.height = 4;
  for (int y = 0; y < t.height; ++y)
    for (int x = 0; x < t.width; ++x)
      t.rgba.insert(t.rgba.end(), {rgb[0], rgb[1], rgb[2], static_cast<std::uint8_t>(alphaOf(x))});
  return t;
}

// Three cards of an alpha-masked material with `texture`, each folded along a vertical edge
// (texture u = 1 there, 0 at both far edges) with both halves on one side of it on screen, before
// a wall: PineTree's bent needle cards in small.
SceneData foldedCards(Texture texture) {
  SceneData s;
  s.name = "folded cards";
  s.materials.push_back(test::flatMaterial({0.8f, 0.8f, 0.8f}));
  Material card = test::flatMaterial({1.0f, 1.0f, 1.0f});
  card.alphaMode = AlphaMode::Mask;
  card.alphaCutoff = 0.5f;
  card.baseColorTexture = 0;
  card.doubleSided = true;
  s.materials.push_back(card);
  s.textures.push_back(std::move(texture));
  test::addQuad(s, {0, 0, -2}, 4, 3, 0);
  const glm::dvec3 folds[3] = {{-0.9, 0.1, 0.0}, {0.25, -0.2, 0.6}, {1.3, 0.3, 1.1}};
  for (const auto& f : folds) {
    Primitive p;
    // The fold at x = 0, one half going back-left, one coming forward-left.
    p.vertices = {{{0, -0.6f, 0}, {1, 0, 0}, {1, 0}},        {{0, 0.6f, 0}, {1, 0, 0}, {1, 1}},
                  {{-0.5f, -0.6f, -0.4f}, {1, 0, 0}, {0, 0}}, {{-0.5f, 0.6f, -0.4f}, {1, 0, 0}, {0, 1}},
                  {{-0.5f, -0.6f, 0.4f}, {1, 0, 0}, {0, 0}},  {{-0.5f, 0.6f, 0.4f}, {1, 0, 0}, {0, 1}}};
    p.indices = {0, 1, 3, 0, 3, 2, 0, 4, 5, 0, 5, 1};
    p.material = 1;
    p.boundsMin = {-0.5f, -0.6f, -0.4f};
    p.boundsMax = {0, 0.6f, 0.4f};
    s.primitives.push_back(std::move(p));
    Instance inst;
    inst.primitive = static_cast<int>(s.primitives.size()) - 1;
    inst.world = glm::translate(glm::dmat4(1.0), f);
    s.instances.push_back(inst);
  }
  return s;
}

// An eight-texel-wide texture, about a texel a pixel on the cards: opaque, or (`fadesAtFold`)
// with its alpha falling to the cut-off a third of a pixel before u = 1 (texel 7 at 0.6,
// texel 0, which u = 1 repeats into, clear), so that at the fold itself it is under the cut-off.
Texture leaf(bool fadesAtFold) {
  return columns("leaf", 8, {50, 150, 60}, [&](int x) { return !fadesAtFold ? 255 : x == 0 ? 0 : x == 7 ? 153 : 255; });
}

// Folded cards of an opaque texture: the fold is a contour, where the card ends on screen; its
// pixels beside the fold get bands. Measured: middle views 21.3 -> 41.2 dB, holes 0.85 % ->
// none; with the contour test switched off, 32.6 dB (the cards' open outline alone).
TEST(Coverage, FoldedCardsEndAtTheirFold) {
  const auto id = renderer().makeResident(foldedCards(leaf(false)));
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent r = againstReference(id, rail);
  expectPlaced("folded cards", r, 15.0, 0.1);
  EXPECT_GT(r.extent.stats.counters.at("coverage_swept_triangles"), 0);
  renderer().release(id);
}

// The same cards with the texture's alpha falling under the cut-off a third of a pixel before
// the fold: there the card ends where its alpha does, inside the fold, and a band beside the fold
// (its texture coordinates the fold's, under the cut-off) is dropped. Measured: middle views
// 21.1 -> 34.9 dB, holes 0.85 % -> none. (Sampling the triangle's own coordinates inside the
// band's pixel instead, clamped to its chord, measured 35.2 dB here and PineTree 42.57 -> 42.64
// dB: too little to keep.)
TEST(Coverage, AlphaEdgesBesideAFold) {
  const auto id = renderer().makeResident(foldedCards(leaf(true)));
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent r = againstReference(id, rail);
  expectPlaced("alpha beside a fold", r, 12.0, 0.1);
  renderer().release(id);
}

// A card with an alpha mask (wavy stripes whose alpha ramps over a few texels, the texture a
// little magnified) before a wall: the stripes' edges are where the texture's alpha crosses the
// cut-off. With the extent a sample says where along the row that crossing lies (alpha extent,
// source_sample.glsl), and the pixel beside it whose centre misses the stripe keeps an alpha
// band, so the stripes' edges land where the reference has them (measured: middle views 21.3
// -> 39.4 dB, holes 0.85 % -> none of the covered pixels).
Texture wavyStripes() {
  Texture t;
  t.name = "stripes";
  t.width = t.height = 64;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const double u = (x + 0.5) / 64.0, v = (y + 0.5) / 64.0;
      const double wave = std::sin(2 * 3.14159265358979 * (5 * u + 0.3 * std::sin(2 * 3.14159265358979 * v)));
      // Transparent near the card's border: its open edges are not what is tested here.
      const bool border = std::min({x, y, 63 - x, 63 - y}) < 4;
      const auto a = border ? std::uint8_t{0}
                            : static_cast<std::uint8_t>(std::clamp(0.5 + 1.5 * wave, 0.0, 1.0) * 255.0 + 0.5);
      t.rgba.insert(t.rgba.end(), {230, 120, 40, a});
    }
  return t;
}

TEST(Coverage, AlphaEdgesPlaceSilhouettes) {
  const auto id = renderer().makeResident(alphaCard("alpha card", wavyStripes(), {0, 0, 0.5}, 1.0, 0.9));
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent r = againstReference(id, rail);
  expectPlaced("alpha card", r, 10.0, 0.1);
  // Peeling orders an alpha band by its window depth as the fragment lists do.
  EXPECT_EQ(differingViews(r.peeled.views, r.estimated.views), 0);
  renderer().release(id);
}

// Needles in a texture: lines of one texel whose alpha peaks at 0.56, magnified to 1.37 pixels
// a texel, so that bilinear filtering leaves each over the cut-off for about a quarter of a
// pixel, at every sub-pixel offset. A needle between two pixel centres is seen by no point
// sample; with the extent the pixel it crosses keeps it as an alpha band. Measured: middle
// views 17.2 dB with point, 29.7 dB with the extent; with the extent but no alpha bands 22.1 dB
// (then as a mean of the views' PSNRs, which is never below the figure from their mean error).
TEST(Coverage, AlphaNeedlesBetweenPixelCentres) {
  Texture t = columns("needles", 48, {40, 160, 60}, [](int x) { return x % 3 == 1 ? 142 : 0; });
  // About 66 of the 96 pixels across (the frame is about 6.5 units wide there): 48 texels at
  // 1.37 pixels each, so the needles, 4.1 pixels apart, fall at every sub-pixel offset.
  const auto id = renderer().makeResident(alphaCard("alpha needles", std::move(t), {0.1, 0, 0.5}, 2.226, 1.2));
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const auto [point, extent, peeled, estimated, qp, qe] = againstReference(id, rail);
  std::printf("alpha needles: middle %.2f -> %.2f dB, holes %.4f -> %.4f\n", test::middlePsnr(qp),
              test::middlePsnr(qe), qp.holes.mean, qe.holes.mean);
  EXPECT_GE(test::middlePsnr(qe), test::middlePsnr(qp) + 10.0);
  EXPECT_GE(qe.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(qe.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// A scene of a wall at z = -2 (material 0) and nothing yet before it (material 1: `colour`).
SceneData wallAnd(const char* name, glm::vec3 colour) {
  SceneData s;
  s.name = name;
  s.materials.push_back(test::flatMaterial({0.8f, 0.7f, 0.6f}));
  s.materials.push_back(test::flatMaterial(colour));
  test::addQuad(s, {0, 0, -2}, 4, 3, 0);
  return s;
}

// Flat panels before a wall: every silhouette is an open edge.
SceneData panels() {
  SceneData s = wallAnd("panels", {0.2f, 0.4f, 0.8f});
  test::addQuad(s, {-0.8, 0, 0}, 0.4, 0.6, 1);
  test::addQuad(s, {0.9, 0.2, 0.6}, 0.3, 0.3, 1);
  test::addQuad(s, {0.1, -0.5, 1.0}, 0.2, 0.5, 0);
  return s;
}

TEST(Coverage, OpenEdgesPlaceSilhouettes) {
  const auto id = renderer().makeResident(panels());
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const auto [point, extent, peeled, estimated, qp, qe] = againstReference(id, rail);
  std::printf("panels: middle %.2f -> %.2f dB\n", test::middlePsnr(qp), test::middlePsnr(qe));
  EXPECT_GE(test::middlePsnr(qe), test::middlePsnr(qp) + 3.0);
  EXPECT_GE(qe.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(qe.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// Louvres: thin boxes (40 cm by 5 cm in section) on vertical axes, turned by 30 degrees, before
// a wall: each shows a wide face and, beside it, a thin one (about half a pixel across), which
// the sweep takes as thin; across their crease the wide face's samples used to reach half a
// pixel (the thin face's place) and their lone sides drew the wide face over it. With creases
// bounding the extents (source_sample.glsl) the wide face ends at the crease and the thin face's
// band holds the rest; the joins across creases stand. Where the thin face's band and the back
// face's contour band share a pixel (they meet at the same edge), the surface nearer at the
// middle of the band's extent is the band layer. And a thin triangle is completed across its diagonal, the
// longest edge that goes on into its face, not across its longest edge, which on a face this
// narrow may be its side. Measured in the middle views at 96x64 (point coverage 22.57 dB, SSIM
// 0.9092): all three 46.65 dB, 0.9936; without the creases 43.40, 0.9866; without the band
// order 40.53, 0.9780; completed across the longest edge 37.76, 0.9565.
SceneData louvres() {
  SceneData s = wallAnd("louvres", {0.9f, 0.9f, 0.85f});
  for (int i = 0; i < 9; ++i) {
    test::addBox(s, {0, 0, 0}, {0.2, 0.8, 0.025}, 1);
    s.instances.back().world = glm::rotate(glm::translate(glm::dmat4(1.0), {-2.0 + 0.5 * i, 0.0, 0.0}),
                                           glm::radians(-30.0), glm::dvec3(0, 1, 0));
  }
  return s;
}

TEST(Coverage, CreasesEndLoneSides) {
  const auto id = renderer().makeResident(louvres());
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent r = againstReference(id, rail);
  std::printf("louvres: middle %.2f -> %.2f dB, SSIM %.4f -> %.4f\n", test::middlePsnr(r.qp),
              test::middlePsnr(r.qe), r.qp.ssim.mean, r.qe.ssim.mean);
  EXPECT_GE(test::middlePsnr(r.qe), 45.0);
  EXPECT_GE(r.qe.ssim.mean, 0.99);
  EXPECT_EQ(differingViews(r.peeled.views, r.estimated.views), 0);
  EXPECT_GE(r.qe.perView.front().q.psnr_db, 45.0);
  EXPECT_GE(r.qe.perView.back().q.psnr_db, 45.0);
  renderer().release(id);
}

// Under resolve shading the extent's code travels in the normal's w and the material in the
// texture coordinates' coarse halves (source_sample.glsl): the same silhouettes as under source
// shading, the panels' and an alpha-masked card's of wavy stripes (whose alpha bands carry their
// part's texture coordinates), both acquisitions forming the same layers, the source views
// exact. Measured in the middle views: panels 22.78 dB -> exact, the card 21.32 -> 41.42 dB.
TEST(Coverage, ResolveShadingPlacesSilhouettesToo) {
  const auto panelsId = renderer().makeResident(panels());
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 8, 1.0, 96.0 / 64.0, 1, 20));
  const PointAndExtent p = againstReference(panelsId, rail, Shading::Resolve);
  expectPlaced("panels, resolve shading", p, 3.0, 1.0);
  EXPECT_EQ(differingViews(p.peeled.views, p.estimated.views), 0);
  renderer().release(panelsId);
  const auto cardsId = renderer().makeResident(alphaCard("alpha card", wavyStripes(), {0, 0, 0.5}, 1.0, 0.9));
  const PointAndExtent c = againstReference(cardsId, rail, Shading::Resolve);
  expectPlaced("alpha card, resolve shading", c, 10.0, 0.1);
  EXPECT_EQ(differingViews(c.peeled.views, c.estimated.views), 0);
  test::expectNoGlError();
  renderer().release(cardsId);
}

// Auto means extent where the compute interpolator runs without visibility estimation and
// either the mode is one asked for accuracy (resolve shading, the hierarchical pipeline) or the
// scene has thin or alpha-masked triangles enough, point otherwise; an explicit extent where it cannot be is refused, naming why.
TEST(Coverage, AutoAndRefusals) {
  const auto id = renderer().makeResident(test::subPixelComb());
  const CameraRail rail(test::testRail({0, 0, 6}, {0, 0, 0}, 4, 1.0, 96.0 / 64.0, 1, 20));
  auto o = options(Pipeline::Dual, 48, 32, Coverage::Auto);
  const FrameStats autoStats = renderer().renderFrame(id, rail, o);
  EXPECT_EQ(autoStats.counters.at("coverage_extent"), 1);
  EXPECT_EQ(autoStats.counters.at("coverage_thin_triangles"), 80) << "40 strips of two triangles";
  o.interpolator = Interpolator::Geometry;
  EXPECT_EQ(renderer().renderFrame(id, rail, o).counters.at("coverage_extent"), 0);
  o.coverage = Coverage::Extent;
  try {
    renderer().renderFrame(id, rail, o);
    ADD_FAILURE() << "extent with the geometry interpolator was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::BadInput);
    EXPECT_NE(std::string(e.what()).find("--coverage extent"), std::string::npos) << e.what();
  }
  o.interpolator = Interpolator::Compute;
  o.shading = Shading::Resolve;
  EXPECT_EQ(renderer().renderFrame(id, rail, o).counters.at("coverage_extent"), 1);
  o.coverage = Coverage::Auto;
  EXPECT_EQ(renderer().renderFrame(id, rail, o).counters.at("coverage_extent"), 1)
      << "resolve shading, the mode asked for accuracy, takes the extent";
  o.visibility = true;
  EXPECT_EQ(renderer().renderFrame(id, rail, o).counters.at("coverage_extent"), 0);
  test::expectNoGlError();
  renderer().release(id);

  // Alpha-masked cards (foliage) make auto take the extent as thin triangles do; opaque boxes
  // (open edges and contours only) leave it at point.
  Texture t;
  t.name = "leaf";
  t.width = t.height = 8;
  for (int i = 0; i < 64; ++i) t.rgba.insert(t.rgba.end(), {60, 140, 50, static_cast<std::uint8_t>(i % 3 ? 255 : 0)});
  SceneData cards = alphaCard("cards", std::move(t), {-0.9, 0, 0.2}, 0.1, 0.4);
  for (int i = 1; i < 10; ++i) test::addQuad(cards, {-0.9 + 0.2 * i, 0, 0.2}, 0.1, 0.4, 1);
  const auto cardsId = renderer().makeResident(cards);
  const FrameStats cardStats = renderer().renderFrame(cardsId, rail, options(Pipeline::Dual, 48, 32, Coverage::Auto));
  EXPECT_EQ(cardStats.counters.at("coverage_extent"), 1);
  EXPECT_EQ(cardStats.counters.at("coverage_masked_triangles"), 20) << "ten cards of two triangles";
  EXPECT_EQ(cardStats.counters.at("coverage_thin_triangles"), 0) << "the masked count decides, not thinness";
  renderer().release(cardsId);
  const auto boxesId = renderer().makeResident(boxes());
  const FrameStats boxStats = renderer().renderFrame(boxesId, rail, options(Pipeline::Dual, 48, 32, Coverage::Auto));
  EXPECT_EQ(boxStats.counters.at("coverage_extent"), 0);
  EXPECT_EQ(boxStats.counters.at("coverage_masked_triangles"), 0);
  // Hierarchical, the pipeline for hard scenes, takes it whatever the scene.
  const FrameStats hierStats =
      renderer().renderFrame(boxesId, rail, options(Pipeline::Hierarchical, 48, 32, Coverage::Auto));
  EXPECT_EQ(hierStats.counters.at("coverage_extent"), 1);
  test::expectNoGlError();
  renderer().release(boxesId);
}

}  // namespace
