#version 430 core
// Source acquisition by depth peeling (thesis 3.3.1). Layer 0 is the ordinary nearest surface;
// layer k keeps only fragments behind layer k-1 by at least the extended depth offset
// delta = d s / (E - s) (3.4.1): d the previous layer's depth, s twice the pixel footprint at d,
// E the rail length. Geometry closer behind its occluder than delta is visible from no camera
// on the rail, so it is never captured. Each layer stores what interpolation needs: the
// view-independent colour, linear depth, and the normal / specular terms for per-view specular.
#include "common.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;
layout(binding = 1) uniform sampler2D uPrevDepth;
uniform int uPeel;             // 0 for the first layer
uniform int uDepthOffset;      // extended depth offset on/off (for measurement)
uniform float uPixelScale;     // s / d: twice the pixel footprint per unit depth
uniform float uRailLength;     // E

layout(location = 0) out vec4 oColor;   // albedo * (ambient + diffuse), alpha 1
layout(location = 1) out float oDepth;  // distance along the view axis; 0 = empty
layout(location = 2) out vec4 oNormal;  // view-space normal, w specular exponent
#ifdef SPECULAR
layout(location = 3) out vec4 oSpecular;
#endif

void main() {
  float z = -fi.pos.z;
  if (uPeel != 0) {
    float prev = texelFetch(uPrevDepth, ivec2(gl_FragCoord.xy), 0).r;
    if (prev <= 0.0) discard;  // nothing was there in front: nothing can be behind
    float delta = 0.0;
    if (uDepthOffset != 0) {
      float s = uPixelScale * prev;
      delta = s >= uRailLength ? 3.0e38 : prev * s / (uRailLength - s);
    }
    // The relative epsilon keeps the previous surface itself from being peeled again.
    if (z <= prev + max(delta, prev * 1.0e-6)) discard;
  }
  vec4 albedo = materialAlbedo(fi.uv);
  vec3 n = normalize(gl_FrontFacing ? fi.normal : -fi.normal);
  oColor = vec4(shadeDiffuse(albedo.rgb, n, 1.0), 1.0);
  oDepth = z;
  oNormal = vec4(n, uSpecular.w);
#ifdef SPECULAR
  oSpecular = vec4(uSpecular.rgb, 1.0);
#endif
}
