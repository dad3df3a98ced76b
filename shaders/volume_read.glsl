// Reading the view volume texel by texel, whatever its layout: by view (layer = view, the
// reference pipelines), by epipolar plane (layer = image row, plane row = view + uViewRow0) or
// the compute interpolator's lines ((row * N + view) * W + x; per texel four 16-bit words: the
// depth key, 0 where empty, and the colour as three halves). With REFOCUS
// defined, readVolume shears the volume as it reads it: view v is shifted right by
// uShear.x + v * uShear.y pixels (its disparity at the new zero-parallax plane), resampled
// linearly between the two nearest texels of its row, edges clamped; depth takes the nearer.
#ifdef VOLUME_LINES
layout(std430, binding = BIND_OUT_LINE_COLOR) readonly buffer LineColor { uvec2 lineColor[]; };
layout(std430, binding = BIND_OUT_LINE_DEPTH) readonly buffer LineDepth { float lineDepth[]; };
#else
layout(binding = 0) uniform sampler2DArray uColor;
layout(binding = 1) uniform sampler2DArray uDepth;
uniform int uEpipolar;     // 0: layer = view; 1: layer = row
uniform int uViewRow0;     // epipolar: plane row of view 0 (after the virtual view)
#endif
uniform ivec2 uTile;       // view size
uniform int uViews;
uniform int uDepthOn;
#ifdef REFOCUS
uniform vec2 uShear;       // x shift of view v in pixels: uShear.x + v * uShear.y
#endif

const float kNoDepth = uintBitsToFloat(0x7F800000u);  // +inf: nothing there

// p is bottom-up within the view, as GL stores it.
vec4 fetchColor(int view, ivec2 p) {
#ifdef VOLUME_LINES
  uvec2 c = lineColor[(p.y * uViews + view) * uTile.x + p.x];
  return vec4(unpackHalf2x16(c.x).y, unpackHalf2x16(c.y), (c.x & 0xFFFFu) != 0u ? 1.0 : 0.0);
#else
  ivec3 t = uEpipolar != 0 ? ivec3(p.x, view + uViewRow0, p.y) : ivec3(p, view);
  return texelFetch(uColor, t, 0);
#endif
}

float fetchDepth(int view, ivec2 p) {
  if (uDepthOn == 0) return kNoDepth;
#ifdef VOLUME_LINES
  return lineDepth[(p.y * uViews + view) * uTile.x + p.x];
#else
  ivec3 t = uEpipolar != 0 ? ivec3(p.x, view + uViewRow0, p.y) : ivec3(p, view);
  return texelFetch(uDepth, t, 0).r;
#endif
}

void readVolume(int view, ivec2 p, out vec4 color, out float depth) {
#ifdef REFOCUS
  // out(x) = in(x - shift); clamped first so the int conversion stays defined.
  float xs = clamp(float(p.x) - (uShear.x + float(view) * uShear.y), -1.0, float(uTile.x));
  float x0f = floor(xs);
  float f = xs - x0f;
  int x0 = clamp(int(x0f), 0, uTile.x - 1);
  int x1 = clamp(int(x0f) + 1, 0, uTile.x - 1);
  color = mix(fetchColor(view, ivec2(x0, p.y)), fetchColor(view, ivec2(x1, p.y)), f);
  depth = fetchDepth(view, ivec2(f < 0.5 ? x0 : x1, p.y));
#else
  color = fetchColor(view, p);
  depth = fetchDepth(view, p);
#endif
}
