#pragma once
// A lenticular panel's calibration in the vendor's own JSON (Looking Glass `visual.json`:
// {"pitch": {"value": ..}, "slope": {..}, "center": {..}, "DPI": {..}, "screenW": {..},
// "screenH": {..}, "flipImageX": {..}, "invView": {..}, "viewCone": {..}}), and the interleave it
// implies: which view each sub-pixel of the panel shows. Pure code (no GL), so the daemon can
// parse a calibration sent on the wire with the same checks. The formula and its sources:
// docs/DISPLAYS.md.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace epivol {

struct Calibration {
  double pitch = 0;      // lenticules per inch, as calibrated (the vendor's `pitch`)
  double slope = 0;      // lenticule slope: panel rows per column of tilt (the vendor's `slope`)
  double center = 0;     // phase of the lenticules at the panel origin, in periods
  double dpi = 0;        // panel pixels per inch
  int screenW = 0;       // panel size in pixels: the native image
  int screenH = 0;
  bool flipImageX = false;  // panel mirrored horizontally
  bool invView = false;     // views run right to left under the lenticules
  std::optional<double> viewCone;  // degrees, when the file has it
  bool operator==(const Calibration&) const = default;
};

// Parses and validates the JSON text. Throws epivol::Error (BadInput) naming the field:
// missing, not {"value": number}, or out of range (pitch, DPI > 0; slope != 0; screen sizes
// whole numbers in 1..16384; flipImageX, invView 0 or 1; viewCone in (0, 180)). Other fields
// of the vendor's file (serial, flipImageY, ...) are ignored.
Calibration parseCalibration(std::string_view json);
Calibration loadCalibration(const std::string& path);  // reads the file, then parses (names it)

// The vendor's derived shader constants (their lenticular shader's pitch, tilt, subp, in units
// of the panel's normalised coordinates u = (x + 0.5) / screenW, v = (y + 0.5) / screenH, with
// y counted from the bottom row as GL does):
//   phase(u, v, i) = fract((u + i * subp + v * tilt) * pitch - center), i = 0, 1, 2 (R, G, B)
struct InterleaveShape {
  double pitch = 0;  // calibration pitch * screenW / DPI * cos(atan(1 / slope))
  double tilt = 0;   // screenH / (screenW * slope), negated when flipImageX
  double subp = 0;   // 1 / (3 * screenW)
};
InterleaveShape interleaveShape(const Calibration& c);

// The same phase in 32-bit fixed point (2^32 = one lenticule period), so the GPU pass and any
// CPU check agree bit for bit: for sub-pixel s = 3 x + i of panel row y (from the bottom),
//   phase = s * perSubpixel + y * perRow + origin   (uint32 arithmetic, wrapping = fract)
//   view  = (phase * views) >> 32, then views - 1 - view when invView.
// Each coefficient is the vendor's phase step rounded to 2^-32, so on a 16384-pixel panel the
// phase is within 1.2e-5 of a period of the double formula; float32 shaders are no closer.
struct InterleavePhase {
  std::uint32_t perSubpixel = 0, perRow = 0, origin = 0;
};
InterleavePhase interleavePhase(const Calibration& c);

// The view shown by sub-pixel `channel` (0 R, 1 G, 2 B) of panel pixel (x, y), y from the bottom.
int interleaveView(const Calibration& c, const InterleavePhase& p, int views, int x, int y,
                   int channel);

// The view-image texel a panel pixel samples (nearest to its centre, the view stretched over the
// panel; mirrored when flipImageX), in integers: tx = ((2 x + 1) W) / (2 screenW).
int interleaveTexel(int panelPixel, int panelSize, int viewSize, bool mirror);

}  // namespace epivol
