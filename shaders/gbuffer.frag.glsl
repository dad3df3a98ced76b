#version 430 core
// Deferred G-buffer (thesis appendix C): albedo, view-space position (depth), normal with the
// specular exponent, specular colour.
#include "common.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;
layout(location = 0) out vec4 gAlbedo;
layout(location = 1) out vec4 gPosition;  // w = 1 where covered
layout(location = 2) out vec4 gNormal;    // xyz normal, w specular exponent
layout(location = 3) out vec4 gSpecular;

void main() {
  vec4 albedo = materialAlbedo(fi.uv);
  vec3 n = normalize(gl_FrontFacing ? fi.normal : -fi.normal);
  gAlbedo = vec4(albedo.rgb, 1.0);
  gPosition = vec4(fi.pos, 1.0);
  gNormal = vec4(n, uSpecular.w);
  gSpecular = vec4(uSpecular.rgb, 1.0);
}
