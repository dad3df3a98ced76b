// The lenticular calibration (vendor JSON), the interleave it implies and the refocus shift,
// all pure code: parsing names the bad field; the fixed-point phase the GPU pass uses stays
// within 1.2e-5 of a period of the vendor's double formula; the refocus shear is exactly the
// difference between an off-axis and a parallel projection.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "epivol/Calibration.h"
#include "epivol/CameraRail.h"
#include "epivol/Error.h"

using namespace epivol;

namespace {

// A Looking Glass Portrait's calibration as the vendor writes it (values of a real unit's
// visual.json shape; the serial and other fields are ignored).
const char* kPortrait = R"({
  "configVersion": "3.0", "serial": "LKG-PORT-0000",
  "pitch": {"value": 52.58737564086914}, "slope": {"value": -7.196136474609375},
  "center": {"value": 0.4321881830692291}, "fringe": {"value": 0.0},
  "viewCone": {"value": 40.0}, "invView": {"value": 1.0}, "verticalAngle": {"value": 0.0},
  "DPI": {"value": 324.0}, "screenW": {"value": 1536.0}, "screenH": {"value": 2048.0},
  "flipImageX": {"value": 0.0}, "flipImageY": {"value": 0.0}, "flipSubp": {"value": 0.0}
})";

std::string errorOf(const std::string& json) {
  try {
    parseCalibration(json);
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::BadInput) << e.what();
    return e.what();
  }
  return "accepted";
}

// kPortrait with one field's text replaced (or removed when `with` is empty).
std::string withField(const std::string& field, const std::string& with) {
  std::string s = kPortrait;
  const auto at = s.find("\"" + field + "\"");
  const auto end = s.find('}', at) + 1;
  s.replace(at, end - at + (with.empty() && s[end] == ',' ? 1 : 0), with);
  return s;
}

}  // namespace

TEST(Calibration, ParsesTheVendorsFormat) {
  const Calibration c = parseCalibration(kPortrait);
  EXPECT_DOUBLE_EQ(c.pitch, 52.58737564086914);
  EXPECT_DOUBLE_EQ(c.slope, -7.196136474609375);
  EXPECT_DOUBLE_EQ(c.center, 0.4321881830692291);
  EXPECT_DOUBLE_EQ(c.dpi, 324.0);
  EXPECT_EQ(c.screenW, 1536);
  EXPECT_EQ(c.screenH, 2048);
  EXPECT_FALSE(c.flipImageX);
  EXPECT_TRUE(c.invView);
  ASSERT_TRUE(c.viewCone);
  EXPECT_DOUBLE_EQ(*c.viewCone, 40.0);
}

TEST(Calibration, BadOrMissingFieldsAreNamed) {
  for (const char* f : {"pitch", "slope", "center", "DPI", "screenW", "screenH", "flipImageX", "invView"}) {
    const std::string m = errorOf(withField(f, ""));
    EXPECT_NE(m.find(std::string("'") + f + "' is missing"), std::string::npos) << m;
  }
  EXPECT_EQ(errorOf(withField("viewCone", "")), "accepted") << "viewCone is optional";
  struct Case {
    const char *field, *text, *says;
  } cases[] = {
      {"pitch", R"("pitch": 52.5)", "'pitch' must be an object {\"value\": number}"},
      {"pitch", R"("pitch": {"value": "52"})", "'pitch' must have a numeric \"value\""},
      {"pitch", R"("pitch": {"value": -1})", "'pitch' must be > 0"},
      {"slope", R"("slope": {"value": 0})", "'slope' must not be 0"},
      {"DPI", R"("DPI": {"value": 0})", "'DPI' must be > 0"},
      {"screenW", R"("screenW": {"value": 1536.5})", "'screenW' must be a whole number"},
      {"screenH", R"("screenH": {"value": 0})", "'screenH' must be a whole number"},
      {"screenH", R"("screenH": {"value": 20000})", "in 1..16384"},
      {"invView", R"("invView": {"value": 2})", "'invView' must be 0 or 1"},
      {"flipImageX", R"("flipImageX": {})", "'flipImageX' must be an object {\"value\": number}"},
      {"viewCone", R"("viewCone": {"value": 180})", "'viewCone' must be in (0, 180)"},
  };
  for (const Case& c : cases) {
    const std::string m = errorOf(withField(c.field, c.text));
    EXPECT_NE(m.find(c.says), std::string::npos) << c.field << ": " << m;
  }
  EXPECT_NE(errorOf("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(errorOf("[1]").find("top level must be a JSON object"), std::string::npos);
  try {
    loadCalibration("/nonexistent/cal.json");
    FAIL() << "a missing file must throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/cal.json"), std::string::npos);
  }
}

TEST(Calibration, ShapeIsTheVendorsDerivedConstants) {
  const Calibration c = parseCalibration(kPortrait);
  const InterleaveShape s = interleaveShape(c);
  // pitch * screenInches * cos(atan(1 / slope)): 52.587 * 1536 / 324 * cos(atan(-0.139)) = 246.9.
  EXPECT_NEAR(s.pitch, 52.58737564086914 * 1536.0 / 324.0 * std::cos(std::atan(1.0 / -7.196136474609375)), 1e-12);
  EXPECT_NEAR(s.pitch, 246.9, 0.05);
  EXPECT_NEAR(s.tilt, 2048.0 / (1536.0 * -7.196136474609375), 1e-15);
  EXPECT_DOUBLE_EQ(s.subp, 1.0 / (3.0 * 1536.0));
  Calibration flipped = c;
  flipped.flipImageX = true;
  EXPECT_DOUBLE_EQ(interleaveShape(flipped).tilt, -s.tilt);
}

// The fixed-point phase against the vendor's formula in double on every sub-pixel of the
// Portrait's 1536 x 2048 panel: within 1.2e-5 of a period (the header's bound), and the view
// differs only where the double phase lies that close to a boundary between two views.
TEST(Calibration, FixedPointPhaseFollowsTheVendorsFormula) {
  Calibration c = parseCalibration(kPortrait);
  c.invView = false;
  const InterleaveShape s = interleaveShape(c);
  const InterleavePhase p = interleavePhase(c);
  const int views = 48;
  double worst = 0;
  long differ = 0, nearBoundary = 0;
  for (int y = 0; y < c.screenH; y += 3)
    for (int x = 0; x < c.screenW; ++x)
      for (int i = 0; i < 3; ++i) {
        const double u = (x + 0.5) / c.screenW, v = (y + 0.5) / c.screenH;
        double a = (u + i * s.subp + v * s.tilt) * s.pitch - c.center;
        a -= std::floor(a);
        const std::uint32_t fixed = static_cast<std::uint32_t>(3 * x + i) * p.perSubpixel +
                                    static_cast<std::uint32_t>(y) * p.perRow + p.origin;
        double d = std::abs(fixed / 4294967296.0 - a);
        d = std::min(d, 1.0 - d);  // on the circle of phases
        worst = std::max(worst, d);
        const int vd = std::min(static_cast<int>(a * views), views - 1);
        const double edge = std::abs(a * views - std::round(a * views)) / views;
        nearBoundary += edge < 1.2e-5;
        if (interleaveView(c, p, views, x, y, i) != vd) {
          ++differ;
          EXPECT_LT(edge, 1.2e-5) << "view differs away from a boundary at " << x << "," << y << "," << i;
        }
      }
  EXPECT_LT(worst, 1.2e-5);
  EXPECT_LE(differ, nearBoundary);
  RecordProperty("worst_phase_error", std::to_string(worst));
  std::printf("fixed-point phase: worst %.3g periods; %ld of %ld sub-pixels pick another view (all at a boundary)\n",
              worst, differ, static_cast<long>(c.screenW) * 3 * ((c.screenH + 2) / 3));
}

TEST(Calibration, ViewInversionAndTexelMapping) {
  Calibration c = parseCalibration(kPortrait);
  const InterleavePhase p = interleavePhase(c);
  c.invView = false;
  const int a = interleaveView(c, p, 45, 100, 200, 1);
  c.invView = true;
  EXPECT_EQ(interleaveView(c, p, 45, 100, 200, 1), 44 - a);
  // The view stretched over the panel: a 64-texel view on a 1536-pixel panel.
  EXPECT_EQ(interleaveTexel(0, 1536, 64, false), 0);
  EXPECT_EQ(interleaveTexel(1535, 1536, 64, false), 63);
  EXPECT_EQ(interleaveTexel(1535, 1536, 64, true), 0);
  EXPECT_EQ(interleaveTexel(7, 64, 64, false), 7);  // same size: the identity
}

// A parallel rail's view sheared by refocusShift lands every point exactly where the off-axis
// rail with that focus projects it, at any depth; from an off-axis rail back to parallel too.
TEST(Refocus, ShiftIsTheOffAxisProjectionsDifference) {
  RailParams p;
  p.center = {0.2, 0.1, 6};
  p.target = {0.2, 0.1, 0};
  p.views = 9;
  p.baseline = 1.5;
  p.aspect = 64.0 / 48.0;
  const CameraRail parallel(p);
  p.focus = 4.5;
  const CameraRail offAxis(p);
  for (int v = 0; v < p.views; ++v)
    for (double z : {-3.0, 0.0, 1.5, 3.0}) {
      const glm::dvec3 pt(0.7, -0.3, z);
      const double dx = offAxis.projectToPixel(pt, v, 64, 48).x - parallel.projectToPixel(pt, v, 64, 48).x;
      EXPECT_NEAR(parallel.refocusShift(v, 64, 4.5), dx, 1e-9) << "view " << v << " z " << z;
      EXPECT_NEAR(offAxis.refocusShift(v, 64, 1e300), -dx, 1e-9);
      EXPECT_NEAR(offAxis.refocusShift(v, 64, 4.5), 0.0, 1e-12);
    }
  EXPECT_GT(parallel.refocusShift(p.views - 1, 64, 4.5), 0) << "the right camera's view moves right";
  EXPECT_THROW(parallel.refocusShift(0, 64, 0.0), Error);
  EXPECT_THROW(parallel.refocusShift(0, 64, NAN), Error);
}
