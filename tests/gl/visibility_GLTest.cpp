// Conservative visibility estimation (thesis 3.4.2, --visibility): layer k + 1 keeps nothing
// behind the source pixels of layer k through which no camera of the rail can see. Cases with
// known answers: a wall with a slit in front of a back wall, where which back-wall pixels some
// camera sees through the slit follows from the rail by a line-plane intersection; the same
// with the wall slanted towards the far cameras (where one reprojection by the rail's extent,
// as the thesis writes it, is not enough); and the atrium. The estimation must never drop a
// fragment a view sees, so the views with it on must equal the views with it off.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include <glm/gtc/matrix_transform.hpp>

#include "epivol/Renderer.h"
#include "support/Frames.h"
#include "support/NoGlErrors.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

using epivol::test::renderer;

// The slit scenes are wide and low: a wall wide enough that its middle is hidden from the whole
// rail, while the back wall seen through the slit reaches a dozen pixels to either side.
constexpr int kSlitW = 160, kSlitH = 32;

using test::counter;
using test::Difference;
using test::difference;
using test::Frame;
using test::expectNoGlError;
Frame render(Renderer::SceneId id, const CameraRail& rail, const RenderOptions& opt) {
  return test::renderViews(id, rail, opt);
}

// A quad like test::addQuad, placed by `world` (its local plane z = 0, normal +z).
void addPlacedQuad(SceneData& s, const glm::dmat4& world, double x0, double x1, double halfH, int material) {
  Primitive p;
  const float a = static_cast<float>(x0), b = static_cast<float>(x1), h = static_cast<float>(halfH);
  p.vertices = {{{a, -h, 0}, {0, 0, 1}, {0, 0}},
                {{b, -h, 0}, {0, 0, 1}, {1, 0}},
                {{b, h, 0}, {0, 0, 1}, {1, 1}},
                {{a, h, 0}, {0, 0, 1}, {0, 1}}};
  p.indices = {0, 1, 2, 0, 2, 3};
  p.material = material;
  p.boundsMin = {a, -h, 0};
  p.boundsMax = {b, h, 0};
  s.primitives.push_back(std::move(p));
  Instance inst;
  inst.primitive = static_cast<int>(s.primitives.size()) - 1;
  inst.world = world;
  s.instances.push_back(inst);
}

// The slit scene: a front wall through the origin, `wallHalf` to either side, turned by
// `turnDeg` about the vertical axis (positive: its left half farther from the rail, so it comes
// nearer towards the slit), with a vertical slit |local x| < kSlit, and a back wall at
// z = kBackZ behind all of it (depth 10; the far plane is just behind it, at 10.5, so the
// erosion's assumption that anything may lie as deep as the far plane costs little here).
constexpr double kSlit = 0.1, kBackZ = -4.0;
constexpr double kTurn = 55.0, kTurnedHalf = 3.0;  // turned, it stays between the rail and the back wall
SceneData slitScene(double turnDeg, double wallHalf) {
  SceneData s;
  s.name = "slit";
  s.materials.push_back(test::flatMaterial({0.8f, 0.5f, 0.3f}));  // front
  s.materials.push_back(test::flatMaterial({0.2f, 0.4f, 0.9f}));  // back
  const glm::dmat4 turn = glm::rotate(glm::dmat4(1.0), glm::radians(turnDeg), glm::dvec3(0, 1, 0));
  addPlacedQuad(s, turn, -wallHalf, -kSlit, 5.0, 0);
  addPlacedQuad(s, turn, kSlit, wallHalf, 5.0, 0);
  test::addQuad(s, {0, 0, kBackZ}, 40.0, 6.0, 1);
  return s;
}

// 9 cameras along x at z = 6 (the middle one, view 4, at the rail centre: `center`'s source),
// looking down -z. The extended depth offset at the front wall (0.2-0.4) is far less than the
// 4 units to the back wall.
constexpr double kWallHalf = 24.0;  // flat: past the frustum of every camera
CameraRail slitRail(double baseline) {
  return CameraRail(test::testRail({0, 0, 6}, {0, 0, 0}, 9, baseline, double(kSlitW) / kSlitH, 1, 10.5));
}

// Geometry's answer for the flat slit scene with source camera `source` (a rail position): per
// source pixel, whether the back wall lies behind the front wall there (a layer 1), and whether
// some view of the rail sees that back-wall point through the slit (at the pixel centre).
struct SlitTruth {
  std::vector<char> layer1, seen;
  long layer1Pixels = 0, seenPixels = 0;
};

SlitTruth slitTruth(const CameraRail& rail, double sourceOffset) {
  SlitTruth t;
  t.layer1.assign(kSlitW * kSlitH, 0);
  t.seen.assign(kSlitW * kSlitH, 0);
  const glm::dvec3 c = rail.params().center + sourceOffset * rail.right();
  for (int py = 0; py < kSlitH; ++py)
    for (int px = 0; px < kSlitW; ++px) {
      const double ndcX = (px + 0.5) / kSlitW * 2 - 1, ndcY = 1 - (py + 0.5) / kSlitH * 2;
      const glm::dvec3 dir = rail.direction() + rail.right() * (ndcX / rail.p00()) + rail.cameraUp() * (ndcY / rail.p11());
      const glm::dvec3 front = c + dir * ((0 - c.z) / dir.z);
      const bool wall = std::abs(front.x) > kSlit && std::abs(front.x) < kWallHalf;
      if (!wall) continue;
      const glm::dvec3 back = c + dir * ((kBackZ - c.z) / dir.z);
      t.layer1[py * kSlitW + px] = 1;
      ++t.layer1Pixels;
      for (int v = 0; v < rail.views(); ++v) {
        const glm::dvec3 cv = rail.position(v);
        const glm::dvec3 cross = cv + (back - cv) * ((0 - cv.z) / (back.z - cv.z));
        if (std::abs(cross.x) < kSlit) {
          t.seen[py * kSlitW + px] = 1;
          ++t.seenPixels;
          break;
        }
      }
    }
  return t;
}

RenderOptions options(Pipeline pipe, Acquisition acq, bool visibility, int w = kSlitW, int h = kSlitH) {
  RenderOptions o;
  o.pipeline = pipe;
  o.width = w;
  o.height = h;
  o.layerReduction = false;
  o.acquisition = acq;
  o.visibility = visibility;
  // Masking changes a source's deeper layers where nothing on the rail sees them, and so what a
  // source asking its neighbour's layers finds held (a pixel or two at their edges): these tests
  // compare views exactly, so dual's sources estimate what the other lacks.
  o.askNeighbour = false;
  return o;
}

// The flat slit from the rail centre: the back wall behind the front wall is layer 1 except in
// the slit. Geometry says which of its pixels a camera sees through the slit; the estimation
// must keep all of them (the views are identical with it on and off), and may keep only pixels
// within its erosion distance of a gap: the rail's half extent in pixels at the front wall's
// depth, measured from the far plane (what it assumes may lie behind), plus its margin and the
// pixel it rounds up and the join it asks for past the crossing (3 pixels in all), from the
// slit's edges and from the image's left and right borders (beyond them the wall may end).
TEST(VisibilityEstimation, SlitKeepsWhatGeometrySeesAndLittleMore) {
  const auto id = renderer().makeResident(slitScene(0, kWallHalf));
  // A rail 8 wide: the back wall shows through the slit up to 12 pixels to either side in the
  // end views, so an erosion that reached half as far would drop some of it.
  const CameraRail rail = slitRail(8.0);
  const SlitTruth truth = slitTruth(rail, 0.0);
  ASSERT_GT(truth.seenPixels, 0);
  ASSERT_LT(truth.seenPixels, truth.layer1Pixels / 3);

  const Frame off = render(id, rail, options(Pipeline::Center, Acquisition::SinglePass, false));
  const Frame on = render(id, rail, options(Pipeline::Center, Acquisition::SinglePass, true));
  expectNoGlError();
  EXPECT_EQ(counter(off.stats, "source0_layer1_pixels"), truth.layer1Pixels);
  const double kept = counter(on.stats, "source0_layer1_pixels");

  // The erosion's reach: half the rail (the source is in the middle), in pixels per unit of 1/z.
  const double reach = 0.5 * kSlitW * rail.p00() * 0.5 * rail.params().baseline;
  const double distance = reach * (1.0 / 6.0 - 1.0 / rail.params().farPlane) + 1.5 + 3.0;
  long bound = 0;
  for (int py = 0; py < kSlitH; ++py) {
    // Columns of the slit's edges in this row: where layer 1 starts and ends.
    std::vector<int> gaps = {-1, kSlitW};
    for (int px = 0; px + 1 < kSlitW; ++px)
      if (truth.layer1[py * kSlitW + px] != truth.layer1[py * kSlitW + px + 1]) gaps.push_back(px);
    for (int px = 0; px < kSlitW; ++px) {
      if (!truth.layer1[py * kSlitW + px]) continue;
      double nearest = 1e9;
      for (int g : gaps) nearest = std::min(nearest, std::abs(px - (g + 0.5)));
      bound += nearest <= distance + 0.5 ? 1 : 0;
    }
  }
  EXPECT_GE(kept, truth.seenPixels) << "fewer layer-1 pixels kept than some camera sees";
  EXPECT_LE(kept, bound) << "kept more than the erosion distance allows";
  EXPECT_LT(kept, truth.layer1Pixels * 0.6) << "the estimation hardly masks anything";
  EXPECT_EQ(counter(on.stats, "visibility_source0_layer1_removed"), truth.layer1Pixels - kept)
      << "every layer-1 pixel is either kept or removed";
  EXPECT_EQ(counter(on.stats, "visibility_removed"), truth.layer1Pixels - kept);

  const Difference d = difference(off, on);
  EXPECT_EQ(d.pixels, 0) << "a view lost what it saw; max |difference| " << d.maxAbs;
  // Coalesced, the masked middle of a wall splits one run into two (each end a lone side), so
  // records need not fall; pixel by pixel they fall by exactly what was removed.
  RenderOptions perPixel = options(Pipeline::Center, Acquisition::SinglePass, false);
  perPixel.coalesce = false;
  const Frame offPerPixel = render(id, rail, perPixel);
  perPixel.visibility = true;
  const Frame onPerPixel = render(id, rail, perPixel);
  EXPECT_EQ(counter(offPerPixel.stats, "active_pixels") - counter(onPerPixel.stats, "active_pixels"),
            truth.layer1Pixels - kept);
  EXPECT_EQ(difference(offPerPixel, onPerPixel).pixels, 0);
  renderer().release(id);
}

// The same slit with the wall turned 55 degrees, nearer to the rail towards the slit from the
// left (or mirrored): a ray from behind a pixel towards the cameras on the slit's side meets the
// wall only after the wall has come nearer, about twice as far out as one reprojection by the
// rail's extent at the pixel's own depth reaches. Both source sets, both acquisitions: the views
// must not change.
TEST(VisibilityEstimation, SlantedWallLosesNothing) {
  for (double turn : {kTurn, -kTurn}) {
    const auto id = renderer().makeResident(slitScene(turn, kTurnedHalf));
    for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual})
      for (Acquisition acq : {Acquisition::SinglePass, Acquisition::Peel}) {
        // The same reach for both: dual's end sources see across the whole rail, center's half.
        const CameraRail rail = slitRail(pipe == Pipeline::Center ? 4.0 : 2.0);
        const std::string what = std::string(pipelineName(pipe)) + " " + std::string(acquisitionName(acq)) +
                                 " turned " + std::to_string(turn);
        const Frame off = render(id, rail, options(pipe, acq, false));
        const Frame on = render(id, rail, options(pipe, acq, true));
        expectNoGlError();
        const Difference d = difference(off, on);
        EXPECT_EQ(d.pixels, 0) << what << ": max |difference| " << d.maxAbs;
        EXPECT_GT(counter(on.stats, acq == Acquisition::Peel ? "visibility_masked" : "visibility_removed"), 0) << what;
        double layer1On = 0, layer1Off = 0;  // dual: the source nearer the turned-away side masks nothing
        for (int s = 0; s < (pipe == Pipeline::Dual ? 2 : 1); ++s) {
          const std::string l1 = "source" + std::to_string(s) + "_layer1_" +
                                 (acq == Acquisition::Peel ? "samples" : "pixels");
          layer1On += counter(on.stats, l1);
          layer1Off += counter(off.stats, l1);
        }
        EXPECT_LT(layer1On, layer1Off) << what;
      }
    renderer().release(id);
  }
}

// Both acquisitions apply the same mask: with visibility on, peeling and single pass still give
// bit-identical views, the same layers and the same active pixels, on the atrium as `epivol
// render` frames it (its view hint; two or three layers per source), 16 views of 128x96.
TEST(VisibilityEstimation, PeelingAndSinglePassAgree) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  const CameraRail rail = test::framedRail(atrium, 16);
  for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual}) {
    const Frame peel = render(id, rail, options(pipe, Acquisition::Peel, true, 128, 96));
    const Frame single = render(id, rail, options(pipe, Acquisition::SinglePass, true, 128, 96));
    expectNoGlError();
    const std::string what(pipelineName(pipe));
    const Difference d = difference(peel, single);
    EXPECT_EQ(d.pixels, 0) << what << ": max |difference| " << d.maxAbs;
    EXPECT_EQ(counter(peel.stats, "active_pixels"), counter(single.stats, "active_pixels")) << what;
    EXPECT_GT(counter(peel.stats, "visibility_masked"), 0) << what;
    EXPECT_GT(counter(single.stats, "visibility_removed"), 0) << what;
    for (int s = 0; s < (pipe == Pipeline::Dual ? 2 : 1); ++s) {
      const std::string ls = "layers_source" + std::to_string(s);
      EXPECT_EQ(counter(peel.stats, ls), counter(single.stats, ls)) << what;
    }
  }
  renderer().release(id);
}

// The atrium (railings, stairs, columns in front of walls) on its default rail, 16 views of
// 128x96: no view may change, pixel for pixel, with either source set, with specular
// (the view-dependent term is shaded per view from the same layers) and with either interpolator,
// while the layers behind the first lose pixels.
TEST(VisibilityEstimation, AtriumViewsUnchanged) {
  const SceneData atrium = builtinScene("atrium", 0);
  const auto id = renderer().makeResident(atrium);
  // As `epivol render` frames it (the scene's view hint): the rail looks along the columns.
  const CameraRail rail = test::framedRail(atrium, 16);
  for (Pipeline pipe : {Pipeline::Center, Pipeline::Dual})
    for (Interpolator interp : {Interpolator::Compute, Interpolator::Geometry})
      for (bool specular : {false, true}) {
        RenderOptions o = options(pipe, Acquisition::SinglePass, false, 128, 96);
        o.interpolator = interp;
        // Visibility estimation takes point coverage (auto's choice with it on; extent refuses it).
        o.coverage = Coverage::Point;
        o.specular = specular;
        const Frame off = render(id, rail, o);
        o.visibility = true;
        const Frame on = render(id, rail, o);
        expectNoGlError();
        const std::string what = std::string(pipelineName(pipe)) + " " + std::string(interpolatorName(interp)) +
                                 (specular ? " specular" : "");
        const Difference d = difference(off, on);
        if (interp == Interpolator::Compute) {
          EXPECT_EQ(d.pixels, 0) << what << ": max |difference| " << d.maxAbs;
        } else {
          // The geometry path blends a join's two ends into the fragments it rasterises; where a
          // kept sample's neighbour was masked, its lone side shows its own colour instead,
          // within half a pixel of the sample: measured 1 pixel of 196608 off by 1.2e-4 (a half
          // float's last bit at that value). Bounded at 1e-4 of the pixels and half an 8-bit
          // step, so that nothing a display shows can change.
          EXPECT_LE(d.pixels, 20) << what;
          EXPECT_LT(d.maxAbs, 0.5 / 255.0) << what;
        }
        EXPECT_GT(counter(on.stats, "visibility_removed"), 0) << what;
        EXPECT_EQ(counter(off.stats, "source0_layer1_pixels") - counter(on.stats, "source0_layer1_pixels"),
                  counter(on.stats, "visibility_source0_layer1_removed"))
            << what;
      }
  renderer().release(id);
}

}  // namespace
