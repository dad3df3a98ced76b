#version 430 core
// Screen-space ambient occlusion (hemisphere samples around the normal, range-checked),
// from the G-buffer's view-space positions. Deterministic: the per-pixel rotation is a hash.
layout(binding = 0) uniform sampler2D gPosition;
layout(binding = 1) uniform sampler2D gNormal;
uniform vec3 uKernel[16];
uniform float uRadius;
uniform mat4 uProj;
uniform float uShift;
out float oAO;

float hash(vec2 p) { return fract(sin(dot(p, vec2(12.9898, 78.233))) * 43758.5453); }

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 P = texelFetch(gPosition, px, 0);
  if (P.w == 0.0) { oAO = 1.0; return; }
  vec3 n = normalize(texelFetch(gNormal, px, 0).xyz);
  float a = hash(vec2(px)) * 6.2831853;
  vec3 rnd = vec3(cos(a), sin(a), 0.0);
  vec3 t = normalize(rnd - n * dot(rnd, n));
  if (any(isnan(t))) t = normalize(cross(n, vec3(0.0, 1.0, 0.1)));
  mat3 tbn = mat3(t, cross(n, t), n);
  vec2 size = vec2(textureSize(gPosition, 0));
  float occ = 0.0;
  for (int i = 0; i < 16; ++i) {
    vec3 s = P.xyz + tbn * uKernel[i] * uRadius;
    vec4 c = uProj * vec4(s, 1.0);
    c.x += uShift * c.w;
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) continue;
    vec4 Q = texelFetch(gPosition, ivec2(uv * size), 0);
    if (Q.w == 0.0) continue;
    float range = smoothstep(0.0, 1.0, uRadius / max(abs(P.z - Q.z), 1e-6));
    occ += (Q.z >= s.z + 0.02 * uRadius ? 1.0 : 0.0) * range;
  }
  oAO = 1.0 - occ / 16.0;
}
