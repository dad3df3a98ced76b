// What a source layer stores for one scene fragment, shaded once at the source pixel; shared by
// depth peeling (peel.frag.glsl) and single-pass acquisition (fraglist.frag.glsl) so both give
// the same layer contents. Fragment shaders only (gl_FrontFacing); may discard (alpha mask).
#include "common.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;
#ifdef RESOLVE
uniform int uMaterialIndex;  // set per draw (ResidentScene::draw)
// How far the texture coordinates move over one source pixel along x and along y, log2 (in
// texture units; the resolve pass adds log2 of the texture's size): the level of detail hardware
// would pick here, per axis, so the interpolator can stretch the x part for each view and tell
// a UV seam from a continuing surface. Taken at the top of main, before any discard
// (derivatives need the whole pixel quad); takeDerivatives() does nothing without RESOLVE.
vec2 gFootprint;
void takeDerivatives() {
  gFootprint = log2(max(vec2(length(dFdx(fi.uv)), length(dFdy(fi.uv))), vec2(1e-12)));
}
// Stored over [-24, 8] in two unorm8 each (coarse, fine: f = hi + lo / 255).
const float kFootprintLow = -24.0, kFootprintRange = 32.0;
#else
void takeDerivatives() {}
#endif

struct SourceSample {
  vec4 color;     // albedo * (ambient + diffuse), alpha 1
  float depth;    // distance along the view axis (> 0)
  vec4 normal;    // view-space normal, w specular exponent
  vec4 specular;  // specular colour, alpha 1
};

SourceSample shadeSourceSample() {
  SourceSample s;
  vec4 albedo = materialAlbedo(fi.uv);
  vec3 n = normalize(gl_FrontFacing ? fi.normal : -fi.normal);
  s.color = vec4(shadeDiffuse(albedo.rgb, n, 1.0), 1.0);
  s.depth = -fi.pos.z;
  s.normal = vec4(n, uSpecular.w);
  s.specular = vec4(uSpecular.rgb, 1.0);
#ifdef RESOLVE
  // Resolve shading (epipolar/ResolveShading.h) shades each output texel itself: the layer
  // carries what that needs instead of a colour. The texture coordinates wrapped into [0, 1)
  // (textures repeat), each as a coarse and a fine half (f = hi + lo / 256, both exact in the
  // RGBA16F target's grid to 2^-19), and the material in the exponent's place.
  vec2 f = fract(fi.uv);
  vec2 hi = floor(f * 256.0) / 256.0;
  vec2 lo = (f - hi) * 256.0;
  s.color = vec4(hi.x, lo.x, hi.y, lo.y);
  s.normal.w = float(uMaterialIndex);
  vec2 fp = clamp((gFootprint - kFootprintLow) / kFootprintRange, 0.0, 1.0) * 255.0;
  vec2 fpHi = floor(fp);
  s.specular = vec4(fpHi.x / 255.0, fp.x - fpHi.x, fpHi.y / 255.0, fp.y - fpHi.y);
#endif
  return s;
}
