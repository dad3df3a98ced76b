// What a source layer stores for one scene fragment, shaded once at the source pixel; shared by
// depth peeling (peel.frag.glsl) and single-pass acquisition (fraglist.frag.glsl) so both give
// the same layer contents. Fragment shaders only (gl_FrontFacing); may discard (alpha mask).
#include "common.glsl"

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } fi;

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
  return s;
}
