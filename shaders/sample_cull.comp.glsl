#version 430 core
// Sample culling (beyond the thesis; ResidentScene::cullToSamples): before the source cameras'
// passes, the triangles that cannot cover a pixel centre of any of their views (up to
// CULL_CAMERAS together; the test is sample_test.glsl's) are left out of their draws.
// A dense mesh seen small has many more triangles than pixels, and on llvmpipe each costs vertex
// work and set-up in the one thread that feeds the rasterizer, whether it covers a sample or not
// (atrium@3 at 256x256: 1.47M triangles, about 100k fragments a source). A triangle is dropped
// only where the rasterizer would draw nothing of it, so the passes write the same layers:
//   - its window-space bounds, widened by CULL_EPS pixels (more than the rasterizer's snapping
//     to 1/256 pixel and the float rounding of the two transforms), hold no pixel centre of the
//     view, or
//   - its material is single-sided and it faces away by more than the same widening allows.
// A triangle with a corner at or behind the eye plane (w <= 0), or any bound not finite, is
// kept: the clipper decides. The kept triangles keep their order (the fragment lists and
// peeling's ties see the same sequence), in three dispatches over every draw at once (a
// dispatch costs about 0.1 ms on llvmpipe: one a draw would be most of a scene of many):
//   CULL_MARK     64 invocations a workgroup, CULL_CHUNK consecutive triangles of one draw each
//                 (a workgroup's are one draw's): a bit per triangle kept, and each chunk's
//                 first place among its workgroup's
//   CULL_SCAN     one workgroup: every workgroup's first place in the list, over all draws, and
//                 each draw's indirect command (count and first index)
//   CULL_SCATTER  the same grid: the kept triangles' corners into the list
// The list holds a draw's corners as its index buffer does (draw-relative; the command adds its
// base vertex).
#define CULL_CHUNK 8   // ResidentScene.cpp, kCullChunk (the kept bits of a chunk's word)
#define CULL_GROUP 64
#define CULL_CAMERAS 8  // ResidentScene::SampleView::kMaxCameras
#define CULL_DRAW_TEXELS (4 + CULL_CAMERAS)  // ResidentScene.cpp, kCullDrawTexels
layout(local_size_x = CULL_GROUP) in;

// Per chunk: bits 0-7 which of its triangles are kept, bits 8-31 its first place in its workgroup.
layout(std430, binding = 0) buffer Chunks { uint chunks[]; };
// Per workgroup (all draws' in draw order): how many it keeps; after CULL_SCAN, its first place
// (coherent: the scan reads what its other invocations wrote).
layout(std430, binding = 1) coherent buffer Groups { uint groups[]; };

// A value per invocation, turned by invocation 0 into their exclusive prefix sums (a serial loop
// over the 64); returns the total, to invocation 0.
shared uint sPrefix[CULL_GROUP];
uint prefixSums() {
  uint n = 0u;
  for (int i = 0; i < CULL_GROUP; ++i) {
    uint c = sPrefix[i];
    sPrefix[i] = n;
    n += c;
  }
  return n;
}

#if defined(CULL_MARK) || defined(CULL_SCATTER)
layout(binding = BIND_CULL_TRIANGLES) uniform usamplerBuffer uTriangles;  // RGB32UI: a triangle's corners
// Per workgroup its draw (R32UI), and per draw CULL_DRAW_TEXELS texels (ResidentScene::Cull):
// ints (first triangle in the index buffer, triangles, base vertex, first workgroup); an int
// (single-sided: 1) and as floats the rounding bounds of x * w, y * w and w (sample_test.glsl);
// then as floats the window rows below: y, w, and x for each camera.
layout(binding = BIND_CULL_GROUP_DRAWS) uniform usamplerBuffer uGroupDraws;
layout(binding = BIND_CULL_DRAW_INTS) uniform isamplerBuffer uDrawInts;
uniform int uGroupBase;  // this dispatch's first workgroup (at most 65535 a dispatch)

int workgroup() { return uGroupBase + int(gl_WorkGroupID.x); }
int drawOf(int group) { return int(texelFetch(uGroupDraws, group).x); }
#endif

#ifdef CULL_MARK
#include "sample_test.glsl"

layout(binding = BIND_CULL_VERTICES) uniform samplerBuffer uVertices;   // RGBA32F: two texels a vertex
// A draw's window rows: its model-view, each camera's offset, the projection, each camera's NDC
// shift (scene.vert.glsl) and the viewport, composed in double on the host: a corner's window
// x * w from each camera, y * w and w (the cameras share the rest: they differ by an offset
// along x).
layout(binding = BIND_CULL_DRAW_ROWS) uniform samplerBuffer uDrawRows;
uniform int uCameras;
uniform vec2 uSize;  // the view in pixels

// Whether triangle t of draw `draw` (its first triangle, count, base vertex, first workgroup in
// `head`) may cover a pixel centre of any camera's view.
bool mayCoverSample(int draw, ivec4 head, bool cullBack, int t) {
  uvec3 c = texelFetch(uTriangles, head.x + t).xyz;
  vec4 a0 = vec4(texelFetch(uVertices, 2 * (head.z + int(c.x))).xyz, 1.0);
  vec4 a1 = vec4(texelFetch(uVertices, 2 * (head.z + int(c.y))).xyz, 1.0);
  vec4 a2 = vec4(texelFetch(uVertices, 2 * (head.z + int(c.z))).xyz, 1.0);
  int rows = CULL_DRAW_TEXELS * draw;
  vec4 windowW = texelFetch(uDrawRows, rows + 3);
  vec3 w = vec3(dot(windowW, a0), dot(windowW, a1), dot(windowW, a2));
  if (leftToClipper(w)) return true;
  float minW = min(w.x, min(w.y, w.z));
  vec3 terms = texelFetch(uDrawRows, rows + 1).yzw;  // the sums' rounding (sample_test.glsl)
  vec4 windowY = texelFetch(uDrawRows, rows + 2);
  vec3 y = vec3(dot(windowY, a0), dot(windowY, a1), dot(windowY, a2)) / w;
  float epsY;
  if (!holdsCentre(min(y.x, min(y.y, y.z)), max(y.x, max(y.y, y.z)), uSize.y, terms.y, terms.z, minW, epsY))
    return false;
  int i = 0;
  if (i < uCameras) do {  // tested at its end (see interpolate.comp.glsl's loops)
    vec4 windowX = texelFetch(uDrawRows, rows + 4 + i);
    vec3 x = vec3(dot(windowX, a0), dot(windowX, a1), dot(windowX, a2)) / w;
    float epsX;
    if (holdsCentre(min(x.x, min(x.y, x.z)), max(x.x, max(x.y, x.z)), uSize.x, terms.x, terms.z, minW, epsX) &&
        !(cullBack && facesAway(x, y, max(epsX, epsY))))
      return true;
  } while (++i < uCameras);
  return false;
}

void main() {
  uint local = gl_LocalInvocationID.x;
  int group = workgroup(), draw = drawOf(group);
  ivec4 head = texelFetch(uDrawInts, CULL_DRAW_TEXELS * draw);
  bool cullBack = texelFetch(uDrawInts, CULL_DRAW_TEXELS * draw + 1).x != 0;
  int chunk = (group - head.w) * CULL_GROUP + int(local);
  uint kept = 0u;
  int k = 0;
  do {
    int t = chunk * CULL_CHUNK + k;
    if (t < head.y && mayCoverSample(draw, head, cullBack, t)) kept |= 1u << k;
  } while (++k < CULL_CHUNK);
  sPrefix[local] = uint(bitCount(kept));
  barrier();
  if (local == 0u) groups[group] = prefixSums();
  barrier();
  chunks[group * CULL_GROUP + int(local)] = kept | (sPrefix[local] << 8);
}
#endif

#ifdef CULL_SCAN
// Per draw, its first workgroup, and after the last draw the number of workgroups.
layout(std430, binding = 2) readonly buffer DrawGroups { uint drawGroups[]; };
// Per draw a DrawElementsIndirectCommand: count, instances, first index, base vertex, base
// instance (the host fills in all but the count and the first index).
layout(std430, binding = 3) buffer Commands { uint commands[]; };
uniform int uDraws;

shared uint sKept;

void main() {
  uint local = gl_LocalInvocationID.x;
  uint total = drawGroups[uDraws];
  uint per = (total + uint(CULL_GROUP) - 1u) / uint(CULL_GROUP);
  uint begin = min(local * per, total), end = min(begin + per, total);
  uint n = 0u;
  for (uint g = begin; g < end; ++g) n += groups[g];
  sPrefix[local] = n;
  barrier();
  if (local == 0u) sKept = prefixSums();
  barrier();
  uint at = sPrefix[local];
  for (uint g = begin; g < end; ++g) {
    uint c = groups[g];
    groups[g] = at;
    at += c;
  }
  memoryBarrierBuffer();
  barrier();
  for (int d = int(local); d < uDraws; d += CULL_GROUP) {
    uint g0 = drawGroups[d], g1 = drawGroups[d + 1];
    uint first = g0 < total ? groups[g0] : sKept;
    uint last = g1 < total ? groups[g1] : sKept;
    commands[5 * d] = 3u * (last - first);
    commands[5 * d + 2] = 3u * first;
  }
}
#endif

#ifdef CULL_SCATTER
layout(std430, binding = 2) writeonly buffer List { uint list[]; };

void main() {
  int group = workgroup();
  ivec4 head = texelFetch(uDrawInts, CULL_DRAW_TEXELS * drawOf(group));
  int chunk = group * CULL_GROUP + int(gl_LocalInvocationID.x);
  uint c = chunks[chunk];
  uint at = groups[group] + (c >> 8);
  // The chunk's first triangle in the index buffer: its draw's, and its place among the draw's.
  int t0 = head.x + (chunk - CULL_GROUP * head.w) * CULL_CHUNK;
  int k = 0;
  do {
    if ((c & (1u << k)) == 0u) continue;
    uvec3 corners = texelFetch(uTriangles, t0 + k).xyz;
    list[3u * at] = corners.x;
    list[3u * at + 1u] = corners.y;
    list[3u * at + 2u] = corners.z;
    ++at;
  } while (++k < CULL_CHUNK);
}
#endif
