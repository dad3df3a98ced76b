// The extended depth offset (thesis 3.4.1, lines 2300-2350), shared by depth peeling and the
// single-pass resolve so both form layers with the same arithmetic: a fragment at linear depth z
// belongs to a layer behind a surface at depth prev only if z > prev + max(delta, 1e-6 prev),
// delta = prev s / (E - s), s twice the pixel footprint at prev, E the rail length. Geometry
// closer behind its occluder than delta is visible from no camera on the rail. The relative
// epsilon keeps the previous surface itself from being taken again.
uniform int uDepthOffset;   // extended depth offset on/off (for measurement)
uniform float uPixelScale;  // s / d: twice the pixel footprint per unit depth
uniform float uRailLength;  // E

bool behindLayer(float z, float prev) {
  float delta = 0.0;
  if (uDepthOffset != 0) {
    float s = uPixelScale * prev;
    delta = s >= uRailLength ? 3.0e38 : prev * s / (uRailLength - s);
  }
  return z > prev + max(delta, prev * 1.0e-6);
}
