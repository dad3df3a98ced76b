// Resolve shading (--shading resolve, renderer/src/epipolar/ResolveShading.h) on llvmpipe:
// texture coordinates, material and the Lambert term are interpolated and every output texel is
// shaded from its own texture sample, where source shading interpolates colours shaded at the
// source pixels. On texture detail near the pixel scale the first must beat the second against
// the per-view reference; on untextured surfaces both shade the same; source views stay exact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Metrics.h"
#include "epivol/Renderer.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

constexpr int kW = 64, kH = 48, kViews = 8;

std::vector<Image8> renderViews(Renderer::SceneId id, const CameraRail& rail, RenderOptions opt,
                                FrameStats* stats = nullptr) {
  opt.width = kW;
  opt.height = kH;
  const FrameStats s = renderer().renderFrame(id, rail, opt);
  if (stats) *stats = s;
  std::vector<Image8> views;
  for (int v = 0; v < rail.views(); ++v) views.push_back(toSrgb8(renderer().readView(v)));
  return views;
}

std::vector<double> psnrs(const std::vector<Image8>& test, const std::vector<Image8>& ref) {
  std::vector<double> out;
  for (size_t v = 0; v < test.size(); ++v) out.push_back(psnr(test[v], ref[v]));
  return out;
}

// Value noise of one texel period: the finest detail a texture can hold.
Texture noiseTexture(int size) {
  Texture t;
  t.name = "noise";
  t.width = t.height = size;
  std::uint32_t state = 12345u;
  for (int i = 0; i < size * size; ++i) {
    state = state * 1664525u + 1013904223u;
    const auto v = static_cast<std::uint8_t>(40 + (state >> 24) % 200);
    t.rgba.insert(t.rgba.end(), {v, static_cast<std::uint8_t>(255 - v), static_cast<std::uint8_t>(v / 2 + 60), 255});
  }
  return t;
}

// A wall textured with noise at about one texel per pixel, a second wall behind it, and an
// untextured box in front (three materials: the texel's material index is exercised).
SceneData texturedScene() {
  SceneData s;
  s.name = "noise-walls";
  s.textures.push_back(noiseTexture(64));
  Material wall = test::flatMaterial({1.0f, 1.0f, 1.0f});
  wall.baseColorTexture = 0;
  s.materials.push_back(wall);                                 // 0: textured
  s.materials.push_back(test::flatMaterial({0.3f, 0.7f, 0.4f}));  // 1: flat
  Material tinted = wall;
  tinted.baseColor = {0.6f, 0.8f, 1.0f, 1.0f};
  s.materials.push_back(tinted);                               // 2: the same texture, tinted
  test::addQuad(s, {0.0, 0.0, -2.0}, 1.6, 1.2, 0);
  test::addQuad(s, {0.0, 0.0, -4.0}, 4.0, 3.0, 2);
  test::addBox(s, {0.3, -0.2, -0.8}, {0.15, 0.15, 0.15}, 1);
  return s;
}

CameraRail wallRail(int views) {
  return CameraRail(test::testRail({0, 0, 2.0}, {0, 0, -2.0}, views, 0.4,
                                   static_cast<double>(kW) / kH, 0.5, 10.0));
}

RenderOptions dual(Shading shading, Acquisition acquisition = Acquisition::Auto) {
  RenderOptions o;
  o.pipeline = Pipeline::Dual;
  o.shading = shading;
  o.acquisition = acquisition;
  return o;
}

TEST(ResolveShading, FineTextureBeatsSourceShadingAndSourceViewsStayExact) {
  const auto id = renderer().makeResident(texturedScene());
  const CameraRail rail = wallRail(kViews);
  RenderOptions ref;
  ref.pipeline = Pipeline::Deferred;
  const auto reference = renderViews(id, rail, ref);
  FrameStats stats;
  const auto resolved = psnrs(renderViews(id, rail, dual(Shading::Resolve), &stats), reference);
  const auto sourced = psnrs(renderViews(id, rail, dual(Shading::Source)), reference);
  EXPECT_EQ(stats.counters.at("shading_resolve"), 1.0);
  EXPECT_GT(stats.memoryBytes.at("resolve_attributes"), 0u);
  // The middle views, where source shading resamples between pixel centres.
  double resolveMid = 0, sourceMid = 0;
  for (int v = 1; v + 1 < kViews; ++v) {
    resolveMid += resolved[static_cast<size_t>(v)] / (kViews - 2);
    sourceMid += sourced[static_cast<size_t>(v)] / (kViews - 2);
  }
  std::printf("middle views against deferred: resolve %.2f dB, source %.2f dB; source views %.2f, %.2f dB\n",
              resolveMid, sourceMid, resolved.front(), resolved.back());
  EXPECT_GT(resolveMid, sourceMid + 3.0) << "resolve " << resolveMid << " dB, source " << sourceMid;
  // The source views (dual: the rail's ends) are the texture sampled as the reference does.
  EXPECT_GE(resolved.front(), 45.0);
  EXPECT_GE(resolved.back(), 45.0);
  renderer().release(id);
}

// Both acquisitions form the same layers bit for bit (acquisition_GLTest), resolve included:
// the texture coordinates and footprints go through the same half grid.
TEST(ResolveShading, PeelingAndSinglePassGiveTheSameViews) {
  const auto id = renderer().makeResident(texturedScene());
  const CameraRail rail = wallRail(kViews);
  const auto peeled = renderViews(id, rail, dual(Shading::Resolve, Acquisition::Peel));
  const auto single = renderViews(id, rail, dual(Shading::Resolve, Acquisition::SinglePass));
  for (int v = 0; v < kViews; ++v) EXPECT_TRUE(std::isinf(psnr(single[v], peeled[v]))) << "view " << v;
  renderer().release(id);
}

// Without textures only the Lambert term's path differs: the normal blended and quantised
// instead of the colour blended. Sixteen materials, each its own colour, the wall's index 5 and
// the box's 10 (binary 0101 and 1010), so that each bit of the index the layers carry (two in
// each coordinate's coarse half) is set in one and clear in the other.
TEST(ResolveShading, UntexturedSurfacesShadeAsSourceShading) {
  SceneData s;
  s.name = "flat";
  for (int m = 0; m < 16; ++m)
    s.materials.push_back(test::flatMaterial({0.2f + 0.05f * m, 0.9f - 0.04f * m, (m % 4) * 0.25f + 0.1f}));
  test::addQuad(s, {0.0, 0.0, -4.0}, 4.0, 3.0, 5);
  test::addBox(s, {0.0, 0.0, -1.0}, {0.3, 0.3, 0.3}, 10);
  const auto id = renderer().makeResident(s);
  const CameraRail rail = wallRail(kViews);
  // With the same coverage (auto takes the extent under resolve shading only): the box's
  // silhouettes are placed alike either way.
  for (Coverage coverage : {Coverage::Point, Coverage::Extent}) {
    RenderOptions resolve = dual(Shading::Resolve), source = dual(Shading::Source);
    resolve.coverage = source.coverage = coverage;
    const auto resolved = renderViews(id, rail, resolve);
    const auto sourced = renderViews(id, rail, source);
    for (int v = 0; v < kViews; ++v) {
      const double p = psnr(resolved[v], sourced[v]);
      std::printf("%s coverage, view %d: resolve against source %.2f dB\n",
                  std::string(coverageName(coverage)).c_str(), v, p);
      EXPECT_GT(p, 45.0) << coverageName(coverage) << " coverage, view " << v;
    }
  }
  renderer().release(id);
}

TEST(ResolveShading, RefusesWhatItCannotShade) {
  const auto id = renderer().makeResident(texturedScene());
  const CameraRail rail = wallRail(4);
  RenderOptions geometry = dual(Shading::Resolve);
  geometry.interpolator = Interpolator::Geometry;
  geometry.width = kW;
  geometry.height = kH;
  try {
    renderer().renderFrame(id, rail, geometry);
    ADD_FAILURE() << "resolve with the geometry interpolator rendered";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::BadInput);
    EXPECT_NE(std::string(e.what()).find("compute interpolator"), std::string::npos) << e.what();
  }
  RenderOptions specular = dual(Shading::Resolve);
  specular.specular = true;
  specular.width = kW;
  specular.height = kH;
  try {
    renderer().renderFrame(id, rail, specular);
    ADD_FAILURE() << "resolve with specular rendered";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::BadInput);
    EXPECT_NE(std::string(e.what()).find("specular"), std::string::npos) << e.what();
  }
  renderer().release(id);
}

// More materials than the attribute texel holds (16): shaded at the source instead, and the
// report says so.
TEST(ResolveShading, TooManyMaterialsShadeAtTheSource) {
  SceneData s;
  s.name = "many";
  for (int m = 0; m < 17; ++m) {
    s.materials.push_back(test::flatMaterial({0.05f * m, 0.5f, 0.3f}));
    test::addQuad(s, {-1.6 + 0.2 * m, 0.0, -2.0}, 0.1, 1.0, m);
  }
  const auto id = renderer().makeResident(s);
  const CameraRail rail = wallRail(4);
  FrameStats stats;
  renderViews(id, rail, dual(Shading::Resolve), &stats);
  EXPECT_EQ(stats.counters.at("shading_resolve"), 0.0);
  s.materials.pop_back();
  s.materials.back().name = "sixteenth";
  s.instances.pop_back();
  const auto fits = renderer().makeResident(s);
  renderViews(fits, rail, dual(Shading::Resolve), &stats);
  EXPECT_EQ(stats.counters.at("shading_resolve"), 1.0);
  renderer().release(fits);
  renderer().release(id);
}

TEST(ResolveShading, IgnoredByTheReferencePipelines) {
  const auto id = renderer().makeResident(texturedScene());
  const CameraRail rail = wallRail(4);
  // Deferred has nothing to resolve: the option is ignored there, as the other epipolar ones.
  RenderOptions deferred;
  deferred.shading = Shading::Resolve;
  deferred.width = kW;
  deferred.height = kH;
  EXPECT_NO_THROW(renderer().renderFrame(id, rail, deferred));
  renderer().release(id);
}

}  // namespace
