#version 430 core
// Writes the interpolated colour. With specular on, Blinn-Phong is evaluated per fragment at the
// fragment's own view (its plane row gives the camera offset), from the source's position and
// normal: the view-dependent term is exact at every view, with no piecewise splits.
#include "common.glsl"

in Epi {
  noperspective vec4 color;
  noperspective vec3 posSrc;
  noperspective vec3 normal;
  noperspective float depth;
  flat vec4 specular;
} ei;

uniform int uSpecularOn;
uniform float uSrcOffset;
uniform float uViewOffset0;
uniform float uViewStep;

layout(location = 0) out vec4 oColor;
#ifdef DEPTH_OUT
layout(location = 1) out float oDepth;
#endif

void main() {
  vec3 c = ei.color.rgb;
  if (uSpecularOn != 0) {
    float view = floor(gl_FragCoord.y) - 1.0;
    float b = uViewOffset0 + view * uViewStep;
    vec3 pos = ei.posSrc + vec3(uSrcOffset - b, 0.0, 0.0);
    c += shadeSpecular(ei.specular, normalize(ei.normal), pos);
  }
  oColor = vec4(c, 1.0);
#ifdef DEPTH_OUT
  oDepth = ei.depth;
#endif
}
