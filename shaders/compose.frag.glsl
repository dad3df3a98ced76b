#version 430 core
// Deferred composition into the view's layer of the view volume.
#include "common.glsl"
layout(binding = 0) uniform sampler2D gAlbedo;
layout(binding = 1) uniform sampler2D gPosition;
layout(binding = 2) uniform sampler2D gNormal;
layout(binding = 3) uniform sampler2D gSpecular;
layout(binding = 4) uniform sampler2D uAO;
uniform int uSpecularOn;
uniform int uAOOn;
layout(location = 0) out vec4 oColor;
#ifdef DEPTH_OUT
layout(location = 1) out float oDepth;
#endif

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 P = texelFetch(gPosition, px, 0);
  if (P.w == 0.0) discard;  // background keeps the cleared value
  vec3 albedo = texelFetch(gAlbedo, px, 0).rgb;
  vec4 N = texelFetch(gNormal, px, 0);
  vec3 n = normalize(N.xyz);
  float ao = uAOOn != 0 ? texelFetch(uAO, px, 0).r : 1.0;
  vec3 c = shadeDiffuse(albedo, n, ao);
  if (uSpecularOn != 0) c += shadeSpecular(vec4(texelFetch(gSpecular, px, 0).rgb, N.w), n, P.xyz);
  oColor = vec4(c, 1.0);
#ifdef DEPTH_OUT
  oDepth = -P.z;
#endif
}
