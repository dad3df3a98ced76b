#version 430 core
// Writes the interpolated colour. With specular on, Blinn-Phong is evaluated per fragment at the
// fragment's own view (its plane row gives the camera offset), from the source's position and
// normal: the view-dependent term is exact at every view, with no piecewise splits.
#include "common.glsl"

in Epi {
  noperspective vec4 color;
  noperspective vec3 posSrc;
  noperspective vec3 normal;
  noperspective float invDepth;
  noperspective float xs;
  flat vec4 specular;
  flat ivec2 run;
} ei;

layout(binding = BIND_LAYER_COLOR) uniform sampler2D uLayerColor;

// A coalesced run spans several source pixels: the colour at this fragment's source column is
// the linear blend of the two nearest pixel centres, as per-pixel quads would have given.
vec3 runColour() {
  float fx = ei.xs - 0.5;
  int w = textureSize(uLayerColor, 0).x;
  int x = clamp(int(floor(fx)), 0, w - 1);
  float t = clamp(fx - float(x), 0.0, 1.0);
  vec3 a = texelFetch(uLayerColor, ivec2(x, ei.run.x), 0).rgb;
  vec3 b = texelFetch(uLayerColor, ivec2(min(x + 1, w - 1), ei.run.x), 0).rgb;
  return mix(a, b, t);
}

uniform int uSpecularOn;
uniform float uSrcOffset;
uniform float uViewOffset0;
uniform float uViewStep;

layout(location = 0) out vec4 oColor;
#ifdef DEPTH_OUT
layout(location = 1) out float oDepth;
#endif

void main() {
  vec3 c = ei.run.y != 0 ? runColour() : ei.color.rgb;
  if (uSpecularOn != 0) {
    float view = floor(gl_FragCoord.y) - float(EPI_VIRTUAL_VIEWS);
    float b = uViewOffset0 + view * uViewStep;
    vec3 pos = ei.posSrc + vec3(uSrcOffset - b, 0.0, 0.0);
    c += shadeSpecular(ei.specular, normalize(ei.normal), pos);
  }
  oColor = vec4(c, 1.0);
#ifdef DEPTH_OUT
  oDepth = 1.0 / ei.invDepth;
#endif
}
