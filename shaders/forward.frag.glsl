#version 430 core
// Multiview forward shading: the same lighting as deferred composition, without SSAO.
#include "common.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;
layout(location = 0) out vec4 oColor;
#ifdef DEPTH_OUT
layout(location = 1) out float oDepth;
#endif
uniform int uSpecularOn;

void main() {
  vec4 albedo = materialAlbedo(fi.uv);
  vec3 n = normalize(gl_FrontFacing ? fi.normal : -fi.normal);
  vec3 c = shadeDiffuse(albedo.rgb, n, 1.0);
  if (uSpecularOn != 0) c += shadeSpecular(uSpecular, n, fi.pos);
  oColor = vec4(c, 1.0);
#ifdef DEPTH_OUT
  oDepth = -fi.pos.z;
#endif
}
