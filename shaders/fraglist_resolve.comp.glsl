#version 430 core
// Single-pass source acquisition, pass 2: one invocation per source pixel forms the pixel's depth
// layers from its fragment list exactly as depth peeling would (DepthPeeler, peel.frag.glsl):
//   layer 0     the fragment peeling's depth test keeps: least window depth (in the depth
//               convention), the first drawn (lowest node index) among equals, and only if it
//               passes against the cleared depth buffer;
//   layer k+1   the same among the fragments behind layer k by the extended depth offset
//               (depth_offset.glsl), which is what peel k+1's discard leaves.
// This is a selection sort run for as many layers as the pixel has (at most uMaxLayers): the
// list is walked once per layer. (Reading lists of up to 32 nodes into private arrays first
// made the resolve about 2x slower on llvmpipe, measured on a loaded 2-core machine: dynamically
// indexed private arrays live in memory per SIMD lane. Atrium pixels have 1.6 fragments each.)
// Layers below uStoredLayers are written into the array textures, which the host has cleared to
// zero (depth 0 = empty; clearing is a fill, much cheaper than storing zeros here); per
// workgroup a histogram of layer counts gives each layer's non-empty pixels.
#include "fraglist.glsl"
#include "depth_offset.glsl"

#ifndef MAX_LAYERS
#define MAX_LAYERS 64
#endif

layout(local_size_x = 8, local_size_y = 8) in;
layout(binding = 0, r32ui) uniform readonly uimage2D uHeads;
// The nodes as an image: on llvmpipe an image load is one gather, a storage-buffer load a loop
// over the lanes.
layout(binding = 5, rgba32ui) uniform readonly uimageBuffer uNodes;
uvec4 nodeAt(uint j) { return imageLoad(uNodes, int(j)); }
// Counters: [0] nodes allocated (the fragment pass's atomic counter), [1] most layers any pixel
// has, [2 + k] pixels with a non-empty layer k.
layout(std430, binding = 1) buffer Counters { uint cNodes; uint cLayers; uint cLayerPixels[]; };
layout(binding = 1, rgba16f) uniform writeonly image2DArray uColor;
layout(binding = 2, r32f) uniform writeonly image2DArray uDepth;
layout(binding = 3, rgba16f) uniform writeonly image2DArray uNormal;
#ifdef LAYER_EXTRA
layout(binding = 4, rgba8) uniform writeonly image2DArray uSpecularOut;
#endif
uniform ivec2 uSize;
uniform int uMaxLayers;     // layers peeling would take at most (options.maxLayers)
uniform int uStoredLayers;  // layers the array textures hold for one source
uniform int uLayerBase;     // the first array layer of this source's (two sources may be kept)
// Per source row, the layers of its deepest pixel (from uRowBase: this source's rows), so the
// interpolator skips the rows where a layer is empty.
layout(std430, binding = 2) buffer RowLayers { uint cRowLayers[]; };
uniform int uRowBase;
shared uint sRowLayers[8];
uniform int uReversed;      // reversed-Z: greater window depth is nearer, cleared to 0

shared uint sHist[MAX_LAYERS + 1];  // pixels of this workgroup by their number of layers

void storeLayer(ivec2 p, int k, uint node) {
  uvec4 head = nodeAt(2u * node), body = nodeAt(2u * node + 1u);
  imageStore(uColor, ivec3(p, uLayerBase + k), vec4(unpackHalf2x16(head.w), unpackHalf2x16(body.x)));
  imageStore(uDepth, ivec3(p, uLayerBase + k), vec4(uintBitsToFloat(head.y), 0.0, 0.0, 0.0));
  imageStore(uNormal, ivec3(p, uLayerBase + k), vec4(unpackHalf2x16(body.y), unpackHalf2x16(body.z)));
#ifdef LAYER_EXTRA
  imageStore(uSpecularOut, ivec3(p, uLayerBase + k), unpackUnorm4x8(body.w));
#endif
}

#ifdef RESOLVE
// Resolve shading's layers keep the code in the normal's w (source_sample.glsl).
float nodeAlpha(uint node) { return unpackHalf2x16(nodeAt(2u * node + 1u).z).y; }
#else
float nodeAlpha(uint node) { return unpackHalf2x16(nodeAt(2u * node + 1u).x).y; }
#endif

// Whether node i may form the layer after one at depth prev (peel.frag.glsl's discard).
bool follows(uint i, float z, float prev, float prevAlpha) {
#ifdef COVERAGE_EXTENT
  return followsLayer(z, nodeAlpha(i) < 0.0, prev, prevAlpha);
#else
  return behindLayer(z, prev);
#endif
}

// Peeling's depth test as an order: key a before key b when a < b (keys are window depths,
// negated under reversed-Z); ties go to the node drawn first.
float sortKey(uvec4 head) {
  float wz = uintBitsToFloat(head.z);
  return uReversed != 0 ? -wz : wz;
}

void main() {
  for (uint i = gl_LocalInvocationIndex; i <= uint(MAX_LAYERS); i += 64u) sHist[i] = 0u;
  if (gl_LocalInvocationIndex < 8u) sRowLayers[gl_LocalInvocationIndex] = 0u;
  barrier();

  ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  int layers = 0;
  if (all(lessThan(p, uSize))) {
    float clearKey = uReversed != 0 ? -0.0 : 1.0;  // the depth buffer's clear value
    uint head = imageLoad(uHeads, p).r;

    float prev = 0.0;
    float prevAlpha = 1.0;  // coverage extent: the colour's alpha tells thin samples and bands
    for (int k = 0; k < uMaxLayers; ++k) {
      uint best = NODE_END;
      float bestKey = 0.0, bestZ = 0.0;
      uint i = head;
      if (i != NODE_END) do {  // tested at its end (see interpolate.comp.glsl's loops)
        uvec4 node = nodeAt(2u * i);
        uint next = node.x;
        float key = sortKey(node);
        float z = uintBitsToFloat(node.y);
        if (key < clearKey && (k == 0 || follows(i, z, prev, prevAlpha)) &&
            (best == NODE_END || key < bestKey || (key == bestKey && i < best))) {
          best = i;
          bestKey = key;
          bestZ = z;
        }
        i = next;
      } while (i != NODE_END);
      if (best == NODE_END) break;
      if (k < uStoredLayers) storeLayer(p, k, best);
      prev = bestZ;
      prevAlpha = nodeAlpha(best);
      ++layers;
    }
    atomicAdd(sHist[layers], 1u);
    if (layers > 0) atomicMax(sRowLayers[gl_LocalInvocationID.y], uint(layers));
  }
  barrier();
  if (gl_LocalInvocationID.x == 0u && p.y < uSize.y && sRowLayers[gl_LocalInvocationID.y] > 0u)
    atomicMax(cRowLayers[uRowBase + p.y], sRowLayers[gl_LocalInvocationID.y]);

  // Thread k adds this workgroup's pixels that have more than k layers to layer k's count.
  for (uint k = gl_LocalInvocationIndex; k < uint(uMaxLayers); k += 64u) {
    uint pixels = 0u;
    for (uint j = k + 1u; j <= uint(uMaxLayers); ++j) pixels += sHist[j];
    if (pixels != 0u) {
      atomicAdd(cLayerPixels[k], pixels);
      atomicMax(cLayers, k + 1u);
    }
  }
}
