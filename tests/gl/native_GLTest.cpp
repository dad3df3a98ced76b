// The lenticular interleave on the GPU (Renderer::readNative) against a CPU implementation of
// the same interleave over the views read back one by one: exactly the same 8-bit image, for
// every volume layout, with and without view inversion and mirroring, a panel larger than the
// views, strips (a panel drawn in several pieces) and refocus. Exact because both pick views
// by the same 32-bit fixed-point phase and fetch texels without filtering (docs/DISPLAYS.md).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <set>
#include <string>

#include "epivol/Calibration.h"
#include "epivol/ImageIO.h"
#include "epivol/Renderer.h"
#include "support/NoGlErrors.h"
#include "support/RunCli.h"
#include "support/TestScenes.h"

using namespace epivol;

namespace {

// A small panel with the Portrait's pitch and slope on a panel a quarter inch wide per 64 pixels:
// about 5 panel pixels per lenticule, so every view appears many times across 64 columns.
Calibration smallPanel(int w, int h, bool invView, bool flip) {
  Calibration c;
  c.pitch = 52.587;
  c.slope = -7.196;
  c.center = 0.432;
  c.dpi = 4.0 * w;
  c.screenW = w;
  c.screenH = h;
  c.invView = invView;
  c.flipImageX = flip;
  return c;
}

// The CPU interleave, written from the formula (Calibration.h) on the views as read back.
Image8 cpuInterleave(const Calibration& c, const std::vector<ImageF>& views) {
  const int n = static_cast<int>(views.size());
  const InterleavePhase phase = interleavePhase(c);
  ImageF out;
  out.width = c.screenW;
  out.height = c.screenH;
  out.rgba.assign(static_cast<std::size_t>(out.width) * out.height * 4, 1.0f);
  for (int row = 0; row < c.screenH; ++row) {
    const int y = c.screenH - 1 - row;  // the formula counts rows from the bottom
    for (int x = 0; x < c.screenW; ++x) {
      const ImageF& any = views[0];
      const int tx = interleaveTexel(x, c.screenW, any.width, c.flipImageX);
      const int ty = interleaveTexel(y, c.screenH, any.height, false);
      for (int i = 0; i < 3; ++i) {
        const int v = interleaveView(c, phase, n, x, y, i);
        out.pixel(x, row)[i] = views[v].pixel(tx, any.height - 1 - ty)[i];
      }
    }
  }
  return toSrgb8(out);
}

struct Setup {
  Pipeline pipeline;
  Interpolator interpolator;
  const char* name;
};

class NativeInterleave : public ::testing::TestWithParam<Setup> {};

// Counts differing 8-bit channels and how many distinct views the panel shows.
void expectSame(const Image8& gpu, const Image8& cpu, const std::string& what) {
  ASSERT_EQ(gpu.width, cpu.width);
  ASSERT_EQ(gpu.height, cpu.height);
  std::size_t differ = 0, lit = 0;
  for (std::size_t i = 0; i < gpu.rgba.size(); ++i) {
    differ += gpu.rgba[i] != cpu.rgba[i];
    lit += i % 4 != 3 && gpu.rgba[i] > 16;
  }
  EXPECT_EQ(differ, 0u) << what << ": channels that differ";
  EXPECT_GT(lit, gpu.rgba.size() / 8) << what << ": a mostly black panel would prove little";
}

TEST_P(NativeInterleave, GpuEqualsCpuExactly) {
  Renderer& r = test::renderer();
  const SceneData atrium = builtinScene("atrium", 0);
  const auto scene = r.makeResident(atrium);
  RenderOptions o;
  o.pipeline = GetParam().pipeline;
  o.interpolator = GetParam().interpolator;
  o.width = 64;
  o.height = 48;
  for (int views : {8, 16}) {
    const RailParams rail = defaultRailFor(atrium.worldBounds(), views, 64.0 / 48.0, atrium.viewHint);
    r.renderFrame(scene, CameraRail(rail), o);
    std::vector<ImageF> vs;
    for (int v = 0; v < views; ++v) vs.push_back(r.readView(v));
    for (bool inv : {false, true})
      for (bool flip : {false, true}) {
        const Calibration c = smallPanel(64, 48, inv, flip);
        const Image8 gpu = toSrgb8(r.readNative(c));
        expectSame(gpu, cpuInterleave(c, vs),
                   std::string(GetParam().name) + " " + std::to_string(views) + " views inv " +
                       std::to_string(inv) + " flip " + std::to_string(flip));
        // Not a trivially uniform image: the panel shows every view somewhere.
        std::set<int> shown;
        const InterleavePhase ph = interleavePhase(c);
        for (int y = 0; y < c.screenH; ++y)
          for (int x = 0; x < c.screenW; ++x) shown.insert(interleaveView(c, ph, views, x, y, 1));
        EXPECT_EQ(static_cast<int>(shown.size()), views);
      }
    // A panel larger than the views (each texel over about 1.5 x 1.5 panel pixels).
    const Calibration big = smallPanel(96, 72, true, false);
    expectSame(toSrgb8(r.readNative(big)), cpuInterleave(big, vs), "96x72 panel");
    // Refocus applies to the native image: the CPU interleave of the sheared views.
    std::vector<ImageF> sheared;
    for (int v = 0; v < views; ++v) sheared.push_back(r.readView(v, ReadOptions{15.0}));
    const Calibration c = smallPanel(64, 48, true, false);
    expectSame(toSrgb8(r.readNative(c, ReadOptions{15.0})), cpuInterleave(c, sheared), "refocused");
  }
  r.release(scene);
}

INSTANTIATE_TEST_SUITE_P(
    Layouts, NativeInterleave,
    ::testing::Values(Setup{Pipeline::Deferred, Interpolator::Compute, "ByView"},
                      Setup{Pipeline::Dual, Interpolator::Geometry, "ByPlane"},
                      Setup{Pipeline::Dual, Interpolator::Compute, "Lines"}),
    [](const auto& info) { return std::string(info.param.name); });

// A panel drawn in strips (tiny readback pieces: a few rows per strip) equals one drawn whole.
TEST(NativeStrips, StripsEqualOnePiece) {
  auto native = [](std::uint64_t piece) {
    Renderer r(Renderer::Options{.debugOutput = true, .readbackPieceBytes = piece});
    const auto scene = r.makeResident(builtinScene("cube", 0));
    RenderOptions o;
    o.pipeline = Pipeline::Multiview;
    o.width = 64;
    o.height = 48;
    r.renderFrame(scene, CameraRail(test::testRail({0.3, 0.2, 6}, {0.3, 0.2, 0}, 10, 1.2, 64.0 / 48.0, 0.5, 50)), o);
    const ImageF img = r.readNative(smallPanel(80, 60, true, false));
    EXPECT_EQ(r.glErrors(), 0u);
    return img;
  };
  const ImageF whole = native(kDefaultReadbackPieceBytes);
  const ImageF strips = native(80 * 20 * 3 / 4);  // 4 x piece / (80 x 20 bytes) = 3 rows a strip
  ASSERT_EQ(whole.rgba.size(), strips.rgba.size());
  std::size_t lit = 0;
  for (std::size_t i = 0; i < whole.rgba.size(); ++i) {
    ASSERT_EQ(whole.rgba[i], strips.rgba[i]) << "float " << i;
    lit += (i % 4 != 3) && whole.rgba[i] > 0.0f;
  }
  // The cube covers about 5 % of the panel: 217 of 14400 colour channels lit when written.
  EXPECT_GT(lit, 100u) << "the cube must be visible, or the comparison proves nothing";
}

// The CLI: --native writes the panel's size; a bad calibration fails naming the field.
TEST(NativeCli, WritesThePanelAndNamesBadFields) {
  const auto dir = test::tempDir("native", "cli");
  {
    std::ofstream f(dir / "cal.json");
    f << R"({"pitch": {"value": 52.587}, "slope": {"value": -7.196}, "center": {"value": 0.43},
             "DPI": {"value": 86.4}, "screenW": {"value": 96}, "screenH": {"value": 128},
             "flipImageX": {"value": 0}, "invView": {"value": 1}, "viewCone": {"value": 40}})";
  }
  {
    std::ofstream f(dir / "bad.json");
    f << R"({"pitch": {"value": 52.587}, "center": {"value": 0.43}})";
  }
  auto ok = test::run("render --scene builtin:cube --detail 0 --views 8 --size 48x64 --calibration cal.json "
                      "--native out/panel.png --refocus 5 --report r.json --quiet", dir);
  ASSERT_EQ(ok.code, 0) << ok.output;
  const Image8 panel = decodePng(readFile(dir / "out/panel.png"));
  EXPECT_EQ(panel.width, 96);
  EXPECT_EQ(panel.height, 128);
  EXPECT_FALSE(std::filesystem::exists(dir / "cube.png")) << "no default quilt beside --native";
  auto bad = test::run("render --scene builtin:cube --detail 0 --views 8 --size 48x64 --calibration bad.json "
                       "--native p.png --quiet", dir);
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.output.find("field 'slope' is missing"), std::string::npos) << bad.output;
  auto lone = test::run("render --scene builtin:cube --detail 0 --native p.png --quiet", dir);
  EXPECT_EQ(lone.code, 1);
  EXPECT_NE(lone.output.find("--native needs --calibration"), std::string::npos) << lone.output;
  auto zero = test::run("render --scene builtin:cube --detail 0 --refocus 0 --quiet", dir);
  EXPECT_EQ(zero.code, 1);
  EXPECT_NE(zero.output.find("--refocus"), std::string::npos) << zero.output;
  std::filesystem::remove_all(dir);
}

}  // namespace
