#version 430 core
// Single-pass source acquisition, pass 1 (beyond the thesis, its 7.4): every fragment of one
// geometry pass, shaded exactly as depth peeling shades it (source_sample.glsl), is appended to
// its pixel's list: a node taken from an atomic counter, linked in front of the pixel's head
// pointer. No depth test: fraglist_resolve.comp.glsl forms the layers. A node index at or past
// uCapacity is counted but not stored (overflow; the counter tells the host).
#include "source_sample.glsl"
#include "fraglist.glsl"

layout(binding = 0, offset = 0) uniform atomic_uint uNodeCount;
layout(binding = 0, r32ui) uniform coherent uimage2D uHeads;
layout(std430, binding = 0) writeonly buffer Nodes { uvec4 uNodes[]; };
uniform int uCapacity;  // nodes the buffer holds

void main() {
  takeDerivatives();
  SourceSample s = shadeSourceSample();  // may discard (alpha mask) before anything is stored
  uint i = atomicCounterIncrement(uNodeCount);
  if (i >= uint(uCapacity)) return;
  uint next = imageAtomicExchange(uHeads, ivec2(gl_FragCoord.xy), i);
#ifdef COVERAGE_EXTENT
  float wz = sourceWindowDepth();
#else
  float wz = gl_FragCoord.z;
#endif
#ifdef LAYER_EXTRA
  uint specular = packUnorm4x8(s.specular);
#else
  uint specular = 0u;
#endif
  uNodes[2u * i] = uvec4(next, floatBitsToUint(s.depth), floatBitsToUint(wz), packHalfLikeTarget(s.color.rg));
  uNodes[2u * i + 1u] = uvec4(packHalfLikeTarget(s.color.ba), packHalfLikeTarget(s.normal.xy),
                              packHalfLikeTarget(s.normal.zw), specular);
}
