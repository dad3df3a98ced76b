// Shared by CaptureActivePixels and DrawDepthLayer: the source layer, the rail in the terms the
// epipolar plane needs, and the one test of whether two neighbouring source pixels are joined,
// so capture (which coalesces runs) and drawing (which emits them) always agree.
// Bindings and limits come from the C++ contract (renderer/src/epipolar/VolumeContract.h).
#ifdef LAYER_ARRAYS
// Several layers of a source in one dispatch (the compute interpolator with single-pass
// acquisition): the acquisition's 2-D arrays, and the slice of the layer being drawn.
layout(binding = BIND_LAYER_COLOR) uniform sampler2DArray uLayerColor;
layout(binding = BIND_LAYER_DEPTH) uniform sampler2DArray uLayerDepth;
layout(binding = BIND_LAYER_NORMAL) uniform sampler2DArray uLayerNormal;
int gLayerSlice = 0;
#define layerFetch(layer, p) texelFetch(layer, ivec3(p, gLayerSlice), 0)
#else
layout(binding = BIND_LAYER_COLOR) uniform sampler2D uLayerColor;
layout(binding = BIND_LAYER_DEPTH) uniform sampler2D uLayerDepth;
layout(binding = BIND_LAYER_NORMAL) uniform sampler2D uLayerNormal;
#define layerFetch(layer, p) texelFetch(layer, p, 0)
#endif

uniform vec2 uSize;         // W, H of a view
uniform float uP00, uP11;
uniform float uSrcShift;    // NDC shift of the source camera
uniform float uViewStep;    // b(view + 1) - b(view)
uniform int uViews;         // N

struct Sample {
  float xs;     // source column (continuous, pixels)
  float z;      // depth
  vec4 color;
  vec3 normal;
};

// The ray through a source pixel at unit depth (z = 1), for a source camera whose focus plane
// shifts NDC x by srcShift (uSrcShift: this pass's source), without dividing per pixel (the
// factors depend on uniforms alone and are hoisted out of loops; llvmpipe divides for real).
vec3 sourceRayIn(float xs, float ys, float srcShift) {
  return vec3(xs * (2.0 / (uSize.x * uP00)) - (1.0 + srcShift) / uP00, (ys * (2.0 / uSize.y) - 1.0) / uP11, -1.0);
}
// The pixel's view-space position at depth z.
vec3 sourcePositionIn(float xs, float ys, float z, float srcShift) { return z * sourceRayIn(xs, ys, srcShift); }
vec3 sourcePosition(float xs, float ys, float z) { return sourcePositionIn(xs, ys, z, uSrcShift); }

#ifdef SEGMENT_SAMPLES
// The including shader has the row in memory already (the compute interpolator's shared copy).
Sample segmentSample(ivec2 p);
Sample fetch(ivec2 p) { return segmentSample(p); }
#else
Sample fetch(ivec2 p) {
  Sample s;
  s.xs = float(p.x) + 0.5;
  s.z = layerFetch(uLayerDepth, p).r;
  s.color = layerFetch(uLayerColor, p);
  s.normal = layerFetch(uLayerNormal, p).xyz;
  return s;
}
#endif

// Pixels of disparity change per unit of 1/z between the two virtual views.
float disparityScale() { return 0.5 * uSize.x * uP00 * abs(uViewStep) * float(uViews + 1); }

// Whether pixels l and r (r = l + 1) are joined: 1 when their normals face the same way and
// either one's tangent plane predicts the other's depth within 2 % (one surface; the normal
// check keeps a silhouette's grazing tangent plane from "predicting" the wall behind it); 2 when
// only their disparities differ by under a pixel over the whole rail (joining cannot tear anything visible, but they may be two thin objects
// with a gap between them, so the join is treated like a silhouette for the bias); 0 otherwise.
// Symmetric, so both pixels agree.
#ifdef COVERAGE_EXTENT
// With coverage extent (the compute interpolator): whether the samples at column x and x + 1 are
// apart although their depths would join them. Thin samples that do not both cover their common
// pixel edge are two thin objects with a gap between them, unless they are one surface (kind 1)
// and both cover their pixel centres (the surface's next triangle covers the rest of the pixel);
// a band's sample (one that misses its centre) joins only across the edge it covers.
bool coverageApart(Sample l, Sample r, bool oneSurface);
#endif
// surfaceJoin: the same for pixels of the source camera with shift srcShift, from depth and
// normals alone.
// l's tangent plane meets r's ray at depth dot(n_l, p_l) / dot(n_l, d_r) (p = z d): the tests
// below are that, and the disparity of 1/z_l - 1/z_r, multiplied out.
int surfaceJoin(Sample l, Sample r, float ys, float srcShift) {
  if (l.z <= 0.0 || r.z <= 0.0) return 0;
  vec3 dl = sourceRayIn(l.xs, ys, srcShift), dr = sourceRayIn(r.xs, ys, srcShift);  // rays with unit depth
  float nl = dot(l.normal, dr), nr = dot(r.normal, dl);
  bool okL = abs(nl) > 1e-4 && abs(l.z * dot(l.normal, dl) - r.z * nl) < 0.02 * r.z * abs(nl);
  bool okR = abs(nr) > 1e-4 && abs(r.z * dot(r.normal, dr) - l.z * nr) < 0.02 * l.z * abs(nr);
  bool oneSurface = (okL || okR) && dot(l.normal, r.normal) > 0.0;
  if (!oneSurface && disparityScale() * abs(r.z - l.z) >= l.z * r.z) return 0;
  return oneSurface ? 1 : 2;
}

int joinKind(Sample l, Sample r, float ys) {
  int kind = surfaceJoin(l, r, ys, uSrcShift);
#ifdef COVERAGE_EXTENT
  if (kind != 0 && coverageApart(l, r, kind == 1)) return 0;
#endif
  return kind;
}

// Primitive coalescing (thesis 3.4.3). A run is a chain of pixels s .. e joined as one surface
// (kind 1) whose 1/z stays within tol (a quarter pixel of disparity over the rail) of the chord
// from s to e: one quad from centre s to centre e then moves like the per-pixel quads would (a
// point's position in a view is linear in 1/z), and the fragment shader fetches each fragment's
// colour from the layer at its source column. The chord test is O(1) per step: every interior
// pixel k bounds the chord's slope to [(1/z_k - 1/z_s -+ tol) / (k - s)], and a new end is
// accepted while its slope stays inside all those bounds. Runs end at least at every block
// boundary (every uRunLimit pixels), so capture scans each block on its own.
uniform int uRunLimit;

// The chord test, one pixel at a time: a chord from a run's first pixel (its 1/z: start) within
// tol of every pixel taken so far, its slope bounded to [lo, hi].
struct Chord {
  float start, lo, hi;
};
Chord chordFrom(float start) { return Chord(start, -3.0e38, 3.0e38); }
// Whether the pixel `steps` pixels on from the first (its 1/z: w) extends the run; if so the
// bounds narrow to it.
bool chordTakes(inout Chord c, int steps, float w, float tol) {
  float rn = 1.0 / float(steps);
  float slope = (w - c.start) * rn;
  if (slope < c.lo || slope > c.hi) return false;
  c.lo = max(c.lo, slope - tol * rn);
  c.hi = min(c.hi, slope + tol * rn);
  return true;
}
float chordTolerance() { return 0.25 / max(disparityScale(), 1e-12); }
// The last pixel a run from pixel s may reach: the next block's first (uRunLimit is a power of
// two, VolumeContract.h; on llvmpipe an integer division is a real one, in every pass).
int runLimit(int s) { return min(int(uSize.x) - 1, (s | (uRunLimit - 1)) + 1); }

// The last pixel of the run from pixel s (s: no run).
int runEnd(int s, int y) {
  int limit = runLimit(s), e = s;
  float ys = float(y) + 0.5;
  float tol = chordTolerance();
  Sample last = fetch(ivec2(s, y));
  Chord chord = chordFrom(1.0 / last.z);
  if (e < limit) do {  // tested at its end: see interpolate.comp.glsl's loops
    Sample next = fetch(ivec2(e + 1, y));
    if (joinKind(last, next, ys) != 1 || !chordTakes(chord, e + 1 - s, 1.0 / next.z, tol)) break;
    last = next;
  } while (++e < limit);
  return e;
}
