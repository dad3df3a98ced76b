// What a source layer stores for one scene fragment, shaded once at the source pixel; shared by
// depth peeling (peel.frag.glsl) and single-pass acquisition (fraglist.frag.glsl) so both give
// the same layer contents. Fragment shaders only (gl_FrontFacing); may discard (alpha mask).
#include "common.glsl"
#include "coverage_code.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;
#ifdef RESOLVE
uniform int uMaterialIndex;  // set per draw (ResidentScene::draw)
// How far the texture coordinates move over one source pixel along x and along y, log2 (in
// texture units; the resolve pass adds log2 of the texture's size): the level of detail hardware
// would pick here, per axis, so the interpolator can stretch the x part for each view and tell
// a UV seam from a continuing surface. takeDerivatives() runs at the top of main, before any
// discard (derivatives need the whole pixel quad); with COVERAGE_EXTENT it also takes the
// alpha extent (takeAlphaExtent), as it does alone under source shading.
vec2 gFootprint;
#ifdef COVERAGE_EXTENT
void takeAlphaExtent();
#endif
void takeDerivatives() {
  gFootprint = log2(max(vec2(length(dFdx(fi.uv)), length(dFdy(fi.uv))), vec2(1e-12)));
#ifdef COVERAGE_EXTENT
  takeAlphaExtent();
#endif
}
// Stored over [-24, 8] in two unorm8 each (coarse, fine: f = hi + lo / 255).
const float kFootprintLow = -24.0, kFootprintRange = 32.0;
#elif defined(COVERAGE_EXTENT)
void takeAlphaExtent();
void takeDerivatives() { takeAlphaExtent(); }
#else
void takeDerivatives() {}
#endif

#ifdef COVERAGE_EXTENT
// Coverage extent, stage 2 of 2 (stage 1: coverage.geom.glsl). For a swept thin triangle, the
// part of this pixel its chord on the row centre covers, completed across the triangle's
// diagonal (coverage.geom.glsl), where that edge is shared, to the parallelogram (a strip's
// other half); for a wide one, the part on the inner side
// of its open edges and creases (openSpan), where one crosses the pixel on the row centre. Stored
// in the colour's alpha, which source shading leaves at 1 (under resolve shading in the
// normal's w, whose material moves into the coordinates' coarse halves), as coverage_code.glsl
// says: the extent in 31sts of the pixel, negated for a band's fragment (coverage.geom.glsl; its
// layers follow the ordinary ones), and which ends are creases. A fragment of the swept outline whose chord misses the pixel is
// discarded. The compute interpolator (interpolate.comp.glsl, codeOf) spans a lone side
// over exactly it. Without COVERAGE_SWEPT the draw has no sweep (its primitive has no swept
// triangle): every fragment is an ordinary one.
#ifdef COVERAGE_SWEPT
flat in vec4 coverPQ;
flat in vec3 coverR;
flat in vec3 coverWindowZ;
flat in vec4 coverStripA, coverStripB;
#else
const vec4 coverPQ = vec4(0.0);
const vec3 coverR = vec3(0.0);
const vec3 coverWindowZ = vec3(0.0);
const vec4 coverStripA = vec4(0.0), coverStripB = vec4(0.0);
#endif

// What coverage.geom.glsl says of this fragment's triangle: its kind (0 wide, 1 thin, 2 a thin
// one's band, 3 a wide one's band), its open edges, contours included, and its creases (bit 0
// p q, 1 q r, 2 r p).
int coverKind() { return int(coverR.z + 0.5) & 3; }
int coverOpen() { return (int(coverR.z + 0.5) >> 2) & 7; }
int coverCrease() { return int(coverR.z + 0.5) >> 5; }

// The part of the row through y within [x0, x0 + 1] on the inner side of every open edge and
// crease of triangle v that crosses the row (lo, hi; empty when lo > hi), and which of its ends
// a crease makes. Its other edges do not bound it: a neighbour of the same surface goes on
// across them.
vec2 openSpan(vec2 v[3], int open, int crease, float y, float x0, out bvec2 atCrease) {
  vec2 span = vec2(x0, x0 + 1.0);
  atCrease = bvec2(false);
  for (int k = 0; k < 3; ++k) {
    vec2 a = v[k], b = v[(k + 1) % 3], c = v[(k + 2) % 3];
    int bit = 1 << k;
    if (((open | crease) & bit) == 0 || a.y == b.y || y < min(a.y, b.y) || y > max(a.y, b.y)) continue;
    bool isCrease = (open & bit) == 0;
    float x = mix(a.x, b.x, (y - a.y) / (b.y - a.y));
    float xc = mix(a.x, b.x, (c.y - a.y) / (b.y - a.y));  // the edge's line at c's height
    if (c.x > xc) {
      if (x > span.x) atCrease.x = isCrease;
      span.x = max(span.x, x);
    } else {
      if (x < span.y) atCrease.y = isCrease;
      span.y = min(span.y, x);
    }
  }
  return span;
}

// The chord of triangle (a, b, c) on the row at height y: (lo, hi), empty when lo > hi.
vec2 rowChord(vec2 a, vec2 b, vec2 c, float y) {
  vec2 span = vec2(3.0e38, -3.0e38);
  vec2 v[3] = vec2[3](a, b, c);
  for (int k = 0; k < 3; ++k) {
    vec2 p = v[k], q = v[(k + 1) % 3];
    if ((y < min(p.y, q.y)) || (y > max(p.y, q.y))) continue;
    float x = p.y == q.y ? p.x : mix(p.x, q.x, (y - p.y) / (q.y - p.y));
    float x2 = p.y == q.y ? q.x : x;
    span = vec2(min(span.x, min(x, x2)), max(span.y, max(x, x2)));
  }
  return span;
}

// The part of this fragment's pixel on the row centre that its triangle's surface covers, in
// window x: a thin triangle's chord (completed across its diagonal, coverage.geom.glsl: a lone
// needle has no other half), a wide one's part inside its open edges and creases (it goes on across the
// others), the whole pixel otherwise. `right`: the part lies right of the pixel centre (a
// band's, or a wide triangle's whose open edge leaves its right side); `atCrease`: which ends a
// crease makes.
vec2 surfaceSpan(out bool right, out bvec2 atCrease) {
  int kind = coverKind(), open = coverOpen(), crease = coverCrease();
  atCrease = bvec2(false);
  vec2 p = coverPQ.xy, q = coverPQ.zw, r = coverR.xy;
  float y = gl_FragCoord.y, x0 = floor(gl_FragCoord.x), centre = gl_FragCoord.x;
  right = false;
  if (kind == 1 || kind == 2) {
    vec2 own = rowChord(p, q, r, y);
    // A strip's lines (coverage.geom.glsl): its chord is the strip's, between them.
    vec4 a = coverStripA, b = coverStripB;
    if (a != b && abs(a.w - a.y) > 1e-6 && abs(b.w - b.y) > 1e-6) {
      float xa = mix(a.x, a.z, (y - a.y) / (a.w - a.y)), xb = mix(b.x, b.z, (y - b.y) / (b.w - b.y));
      right = own.x > centre;
      return vec2(min(xa, xb), max(xa, xb));
    }
    vec2 span = own;
    if (((open | crease) & 1) == 0 && y >= min(p.y, q.y) && y <= max(p.y, q.y)) {
      vec2 other = rowChord(p, q, p + q - r, y);
      span = vec2(min(span.x, other.x), max(span.y, other.y));
    }
    right = own.x > centre;
    return span;
  }
  if ((open | crease) == 0) return vec2(x0, x0 + 1.0);
  vec2 span = openSpan(vec2[3](p, q, r), open, crease, y, x0, atCrease);
  right = span.x + span.y > 2.0 * centre;
  return span;
}

// Alpha extent: a material with an alpha cut-off (mask, or blend taken at 0.5) ends where its
// texture's alpha crosses the cut-off, as a surface ends at an open edge; at a pixel centre
// that is point sampling again. Here the alpha is also sampled a quarter and half a pixel to
// either side along the row (textureGrad with the pixel's own derivatives, so at the centre's
// level of detail) and taken as linear between the five: a sample over the cut-off keeps the
// part of its pixel around its centre that stays over it (gAlphaSpan); a fragment under it with
// a part over it (a needle of the texture between pixel centres, or an edge within half a
// pixel) is kept as an alpha band (gAlphaBand): its extent that part (of two, the one more of
// which the surface covers: surfaceSpan), its colour the texture's at the part's middle, its
// layer after the ordinary ones as a band's (its window depth as uBandDepth says:
// sourceWindowDepth). Any other fragment under the cut-off is discarded, as materialAlbedo
// discards it.
uniform vec2 uBandDepth;  // a band's window depth: depth * x + y (SourceLayers.h)
vec4 gAlbedo = vec4(1.0);  // takeAlphaExtent sets it first
vec2 gAlphaSpan = vec2(0.0, 1.0);  // of the pixel, along the row
bool gAlphaBand = false;
vec2 gSampleUv = fi.uv;  // an alpha band's are its part's middle (resolve shading samples there)
#ifdef ALPHA_EXTENT
// Where alpha crosses the cut-off c between a sample at offset o (pixels from the centre) and
// the next, a quarter pixel on, as a fraction of the pixel.
float alphaCrossing(float a, float b, float o, float c) { return 0.5 + o + (c - a) / (b - a) * 0.25; }
// How much of part `a` (of the pixel) the surface covers (`s`, the same).
float overlap(vec2 a, vec2 s) { return min(a.y, s.y) - max(a.x, s.x); }
void alphaExtent() {
  vec2 uvDx = dFdx(fi.uv), uvDy = dFdy(fi.uv);
  float c = uAlphaCutoff;
  // Named, not an array: llvmpipe keeps a dynamically indexed array in memory for every
  // fragment, taken or not.
  float a0 = uBaseColor.a * textureGrad(uBaseColorTex, fi.uv - 0.5 * uvDx, uvDx, uvDy).a;
  float a1 = uBaseColor.a * textureGrad(uBaseColorTex, fi.uv - 0.25 * uvDx, uvDx, uvDy).a;
  float a2 = gAlbedo.a;
  float a3 = uBaseColor.a * textureGrad(uBaseColorTex, fi.uv + 0.25 * uvDx, uvDx, uvDy).a;
  float a4 = uBaseColor.a * textureGrad(uBaseColorTex, fi.uv + 0.5 * uvDx, uvDx, uvDy).a;
  if (a2 >= c) {
    gAlphaSpan.x = a1 < c ? alphaCrossing(a1, a2, -0.25, c) : a0 < c ? alphaCrossing(a0, a1, -0.5, c) : 0.0;
    gAlphaSpan.y = a3 < c ? alphaCrossing(a2, a3, 0.0, c) : a4 < c ? alphaCrossing(a3, a4, 0.25, c) : 1.0;
    return;
  }
  // The parts over the cut-off right and left of the centre, each from its nearest sample over
  // it outwards (empty: lo >= hi).
  vec2 right = a3 >= c ? vec2(alphaCrossing(a2, a3, 0.0, c), a4 >= c ? 1.0 : alphaCrossing(a3, a4, 0.25, c))
             : a4 >= c ? vec2(alphaCrossing(a3, a4, 0.25, c), 1.0)
                       : vec2(1.0);
  vec2 left = a1 >= c ? vec2(a0 >= c ? 0.0 : alphaCrossing(a0, a1, -0.5, c), alphaCrossing(a1, a2, -0.25, c))
            : a0 >= c ? vec2(0.0, alphaCrossing(a0, a1, -0.5, c))
                      : vec2(0.0);
  bool unused;
  bvec2 unusedEnds;
  vec2 surface = surfaceSpan(unused, unusedEnds) - floor(gl_FragCoord.x);
  float wr = overlap(right, surface), wl = overlap(left, surface);
  if (wr <= 0.0 && wl <= 0.0) discard;
  gAlphaBand = true;
  gAlphaSpan = wr >= wl ? right : left;
  gSampleUv = fi.uv + uvDx * (0.5 * (gAlphaSpan.x + gAlphaSpan.y) - 0.5);
  gAlbedo.rgb = (uBaseColor * textureGrad(uBaseColorTex, gSampleUv, uvDx, uvDy)).rgb;
}
#endif
// Only programs for materials with a cut-off have it (ALPHA_EXTENT: SourceLayers.h,
// drawSourceScene): llvmpipe runs its samples for every fragment of a program that has them,
// whether a branch takes them or not.
void takeAlphaExtent() {
  gAlbedo = uBaseColor * texture(uBaseColorTex, fi.uv);
#ifdef ALPHA_EXTENT
  if (uAlphaCutoff >= 0.0) alphaExtent();
#else
  if (uAlphaCutoff >= 0.0 && gAlbedo.a < uAlphaCutoff) discard;
#endif
}
// A swept band's window depth (as its triangle's) at the middle of its extent (coverageCode,
// bandWindowDepth), where gHasBandDepth.
bool gHasBandDepth = false;
float gBandDepth = 0.0;
// The window depth this fragment is ordered by: an alpha band's and a swept band's behind every
// triangle.
float sourceWindowDepth() {
  if (gHasBandDepth) return gBandDepth * uBandDepth.x + uBandDepth.y;
  return gAlphaBand ? gl_FragCoord.z * uBandDepth.x + uBandDepth.y : gl_FragCoord.z;
}
// The window depth of a swept band's triangle at window x on this fragment's row: its plane's
// (window depth is affine on screen), kept within its corners' range (a sliver seen edge-on has
// a plane that runs away beside it). A band's own depth is its edge's (the copies of the edge's
// corners), and that stays its sample's depth; but two bands beside one centre, a slat's thin
// face and its back face's contour along the same edge, tie there, where on the part of the
// pixel they cover the nearer surface is nearer. So the nearest band is chosen by this.
// False for a triangle without area on screen: the band keeps its edge's depth.
bool bandWindowDepth(float x, out float depth) {
  vec2 p = coverPQ.xy, q = coverPQ.zw, r = coverR.xy, f = vec2(x, gl_FragCoord.y);
  float area = (q.x - p.x) * (r.y - p.y) - (r.x - p.x) * (q.y - p.y);
  vec3 z = coverWindowZ;
  depth = 0.0;
  if (abs(area) < 1e-6) return false;
  float bq = ((f.x - p.x) * (r.y - p.y) - (r.x - p.x) * (f.y - p.y)) / area;
  float br = ((q.x - p.x) * (f.y - p.y) - (f.x - p.x) * (q.y - p.y)) / area;
  depth = clamp(dot(vec3(1.0 - bq - br, bq, br), z), min(z.x, min(z.y, z.z)), max(z.x, max(z.y, z.z)));
  return true;
}

// Whether this fragment is a band's (coverage.geom.glsl): its layers follow the ordinary ones.
bool sweptBand() { return coverKind() >= 2 || gAlphaBand; }

float coverageCode() {
  int kind = coverKind();
  bool band = sweptBand();
  float x0 = floor(gl_FragCoord.x);
  bool right;
  bvec2 atCrease;
  vec2 span = surfaceSpan(right, atCrease);
  vec2 alpha = x0 + gAlphaSpan;
  atCrease = bvec2(atCrease.x && span.x >= alpha.x, atCrease.y && span.y <= alpha.y);
  span = vec2(max(span.x, alpha.x), min(span.y, alpha.y));
  if (band) right = span.x + span.y > 2.0 * gl_FragCoord.x;  // its part lies beside the centre
  if (kind == 0 && !band && span.x <= x0 && span.y >= x0 + 1.0) return 1.0;  // nothing ends here
  vec2 e = clamp(span - x0, 0.0, 1.0);
  // Whether the extent holds the pixel centre is the rasterizer's call, not this arithmetic's:
  // the triangle itself (kinds 0 and 1) covers it, its bands (2 and 3) and an alpha band do
  // not. A lone side spans [lo, hi) of 31sts of the pixel, so the centre is in it exactly when
  // lo <= 15 < hi.
  vec2 q31 = floor(e * 31.0 + 0.5);
  if (!band) return encodeCoverage(q31, false, atCrease);
  if (span.x > span.y || span.y < x0 || span.x > x0 + 1.0) discard;
  if (kind >= 2) gHasBandDepth = bandWindowDepth(0.5 * (max(span.x, x0) + min(span.y, x0 + 1.0)), gBandDepth);
  if (right) return encodeCoverage(vec2(max(q31.x, 16.0), max(q31.y, 16.0)), true, bvec2(false));
  return encodeCoverage(vec2(q31.x, min(q31.y, 15.0)), true, bvec2(false));
}
#endif

struct SourceSample {
  vec4 color;     // albedo * (ambient + diffuse), alpha 1
  float depth;    // distance along the view axis (> 0)
  vec4 normal;    // view-space normal, w specular exponent
  vec4 specular;  // specular colour, alpha 1
};

SourceSample shadeSourceSample() {
  SourceSample s;
#ifdef COVERAGE_EXTENT
  vec4 albedo = gAlbedo;  // takeAlphaExtent has discarded what it does not keep
#else
  vec4 albedo = materialAlbedo(fi.uv);
#endif
  vec3 n = normalize(gl_FrontFacing ? fi.normal : -fi.normal);
  s.color = vec4(shadeDiffuse(albedo.rgb, n, 1.0), 1.0);
  s.depth = -fi.pos.z;
  s.normal = vec4(n, uSpecular.w);
  s.specular = vec4(uSpecular.rgb, 1.0);
#ifdef COVERAGE_EXTENT
  float code = coverageCode();
  s.color.a = code;
#endif
#ifdef RESOLVE
  // Resolve shading (epipolar/ResolveShading.h) shades each output texel itself: the layer
  // carries what that needs instead of a colour. The texture coordinates wrapped into [0, 1)
  // (textures repeat), each as a coarse and a fine half (f = hi + lo / 256, both exact in the
  // RGBA16F target's grid to 2^-19). The material (0..15) is the coarse halves' integer parts,
  // two bits each (exact in a half below 4; the reader takes fract), so that the exponent's
  // place holds the coverage extent's code (1: none).
#ifdef COVERAGE_EXTENT
  vec2 f = fract(gSampleUv);
#else
  vec2 f = fract(fi.uv);
#endif
  // fract() of a value a hair below 0 is 1.0 in float: kept below 1 (lo may then reach 1, which
  // the reader's fract wraps), or the material would read one higher.
  vec2 hi = min(floor(f * 256.0), vec2(255.0)) / 256.0;
  vec2 lo = (f - hi) * 256.0;
  s.color = vec4(hi.x + float(uMaterialIndex & 3), lo.x, hi.y + float(uMaterialIndex >> 2), lo.y);
#ifdef COVERAGE_EXTENT
  s.normal.w = code;
#else
  s.normal.w = 1.0;
#endif
  vec2 fp = clamp((gFootprint - kFootprintLow) / kFootprintRange, 0.0, 1.0) * 255.0;
  vec2 fpHi = floor(fp);
  s.specular = vec4(fpHi.x / 255.0, fp.x - fpHi.x, fpHi.y / 255.0, fp.y - fpHi.y);
#endif
  return s;
}
