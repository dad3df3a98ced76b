#version 430 core
// Resolve shading (beyond the thesis; epipolar/ResolveShading.h): each texel of the Lines volume
// is shaded from its winning sample's interpolated attributes, as the reference pipelines shade
// a fragment: the material's base colour texture sampled at the interpolated coordinates at the
// level of detail the interpolator found for this view, times ambient + Lambert (common.glsl).
// Reads the attribute lines the interpolator wrote (words: key, u14 lod2, v14 lod2,
// lod4 material n.l; interpolate.comp.glsl, storeAttributes) and writes the volume's colour lines (key, colour as three halves), every texel, so the
// volume needs no clear. One invocation per texel: x along the line, y the view, z the row.
#define COMPUTE
#include "common.glsl"

layout(local_size_x = 64) in;
layout(binding = 0, rgba16ui) uniform readonly uimageBuffer uAttributes;
layout(binding = 1, rgba16ui) uniform writeonly uimageBuffer uLines;
uniform uvec3 uDims;  // W, N, H

// Per material: its base colour factor, where its texture lies (group, layer; group -1: none)
// and log2 of the texture's larger side.
struct MaterialEntry {
  vec4 baseColor;
  ivec2 texture;
  float logSize;
  float pad;
};
layout(std140, binding = 0) uniform Materials { MaterialEntry uMaterials[MATERIALS]; };

// One sampler per texture size (ResidentScene::TextureGroup). Sampler arrays may only be indexed
// uniformly, and a texel's material is not, so each group has its own name and branch.
#if TEXTURE_GROUPS > 0
layout(binding = 0) uniform sampler2DArray uGroup0;
#endif
#if TEXTURE_GROUPS > 1
layout(binding = 1) uniform sampler2DArray uGroup1;
#endif
#if TEXTURE_GROUPS > 2
layout(binding = 2) uniform sampler2DArray uGroup2;
#endif
#if TEXTURE_GROUPS > 3
layout(binding = 3) uniform sampler2DArray uGroup3;
#endif
#if TEXTURE_GROUPS > 4
layout(binding = 4) uniform sampler2DArray uGroup4;
#endif
#if TEXTURE_GROUPS > 5
layout(binding = 5) uniform sampler2DArray uGroup5;
#endif
#if TEXTURE_GROUPS > 6
layout(binding = 6) uniform sampler2DArray uGroup6;
#endif
#if TEXTURE_GROUPS > 7
layout(binding = 7) uniform sampler2DArray uGroup7;
#endif

vec4 sampleGroup(int group, vec3 p, float lod) {
  switch (group) {
#if TEXTURE_GROUPS > 0
    case 0: return textureLod(uGroup0, p, lod);
#endif
#if TEXTURE_GROUPS > 1
    case 1: return textureLod(uGroup1, p, lod);
#endif
#if TEXTURE_GROUPS > 2
    case 2: return textureLod(uGroup2, p, lod);
#endif
#if TEXTURE_GROUPS > 3
    case 3: return textureLod(uGroup3, p, lod);
#endif
#if TEXTURE_GROUPS > 4
    case 4: return textureLod(uGroup4, p, lod);
#endif
#if TEXTURE_GROUPS > 5
    case 5: return textureLod(uGroup5, p, lod);
#endif
#if TEXTURE_GROUPS > 6
    case 6: return textureLod(uGroup6, p, lod);
#endif
#if TEXTURE_GROUPS > 7
    case 7: return textureLod(uGroup7, p, lod);
#endif
    default: return vec4(1.0);
  }
}

const uint kNdlMask = (1u << NDL_BITS) - 1u;

void main() {
  ivec3 g = ivec3(gl_GlobalInvocationID);
  int w = int(uDims.x), n = int(uDims.y), h = int(uDims.z);
  if (g.x >= w) return;
  int i = (g.z * n + g.y) * w + g.x;
  uvec4 t = imageLoad(uAttributes, i);
  if (t.x == 0u) {
    imageStore(uLines, i, uvec4(0u));
    return;
  }
  vec2 uv = vec2(t.yz >> 2u) * (1.0 / 16384.0);
  uint material = (t.w & 0x0FFFu) >> NDL_BITS;
  float ndl = float(t.w & kNdlMask) / float(kNdlMask);
  uint lodQ = ((t.y & 3u) << 6) | ((t.z & 3u) << 4) | (t.w >> 12);
  MaterialEntry m = uMaterials[min(material, uint(MATERIALS - 1))];
  vec4 albedo = m.baseColor;
  if (m.texture.x >= 0) {
    float lod = float(lodQ) * (1.0 / 16.0) - 16.0 + m.logSize;  // texture units to texels
    albedo *= sampleGroup(m.texture.x, vec3(uv, float(m.texture.y)), lod);
  }
  vec3 c = shadeLambert(albedo.rgb, ndl, 1.0);
  uint rg = packHalf2x16(c.rg), b = packHalf2x16(vec2(c.b, 0.0));
  imageStore(uLines, i, uvec4(t.x, rg & 0xFFFFu, rg >> 16, b));
}
