#version 430 core
// Coverage extent's selection, per source camera and draw (ResidentScene::selectSwept): of the
// triangles the sweep may take (epipolar/ThinGeometry.h), those it must take from this camera go
// to one index list, drawn through the sweep (coverage.geom.glsl), and the rest to another,
// drawn without it. A triangle must be swept when it may be thin or has an open edge (its static
// flags), or when one of its shared edges is a contour from this camera: the neighbour across
// the edge lies on the same side of it as the triangle's third corner, seen from the camera (both
// on one side of the plane through the camera and the edge; on screen, one side of the edge),
// so that one faces the camera and the other turns away and the surface ends there on screen. A
// solid's contours are a few of its triangles: the rest skip the geometry shader, which costs as
// much as the rest of the pass. Both go to one list, the draw's region of it: the swept from its
// start up, the rest from its end down (the two commands count them and place the second).
// Each workgroup reserves its part of each with one atomic; the order within them is not kept.
// With SAMPLE_CULL the triangles not swept that cannot cover a pixel centre of this camera's view
// (sample_test.glsl) are left out: drawn without the sweep, the rasterizer would draw nothing of
// them. Swept ones are kept whatever their size (the sweep covers parts of pixels).
// Input flags (ResidentScene): bits 0-2 open edges, 3 may be thin, 4-6 has a neighbour, 8-10
// creases, 11-31 its strip lines (1 + index, 0 for none); out: 0-3 as in, 4-6 creases, 7-27 the
// strip.
layout(local_size_x = 256) in;

layout(std430, binding = 0) readonly buffer Vertices { float vertices[]; };      // 8 floats each (Vertex)
layout(std430, binding = 1) readonly buffer Adjacency { uint adjacency[]; };     // 6 per swept triangle
layout(std430, binding = 2) writeonly buffer List { uint list[]; };              // 3 per triangle
layout(std430, binding = 3) writeonly buffer SweptFlags { uint sweptFlags[]; };  // 1 per swept triangle
// Two DrawElementsIndirectCommands per draw (swept, plain): count, instances, first index, base
// vertex, base instance. The plain one's first index starts at the region's end (ResidentScene).
layout(std430, binding = 4) coherent buffer Commands { uint commands[]; };
layout(binding = BIND_EDGE_FLAGS) uniform usamplerBuffer uEdgeFlags;

uniform mat4 uModelView;  // the draw's, of the rail centre camera
uniform float uCamera;    // the source camera's offset along the view-space x axis
uniform int uFirst;       // this dispatch's first sweepable triangle (edge flags, adjacency)
uniform int uCount;       // how many
uniform int uBaseVertex;  // the draw's first vertex
uniform int uRegion;      // the draw's first triangle in the lists
uniform int uCommand;     // the draw's swept command (the plain one follows)
#ifdef SAMPLE_CULL
#include "sample_test.glsl"
uniform vec4 uWindowX, uWindowY, uWindowW;  // the draw's window rows from this camera (sample_test.glsl)
uniform vec3 uWindowTerms;                  // and the rounding bounds of their sums
uniform vec2 uSize;                         // the view in pixels
uniform int uSingleSided;
#endif

shared uint sSwept, sPlain, sSweptBase, sPlainBase;

vec4 objectSpace(uint index) {
  uint v = 8u * (uint(uBaseVertex) + index);
  return vec4(vertices[v], vertices[v + 1u], vertices[v + 2u], 1.0);
}

vec3 cameraSpace(uint index) { return (uModelView * objectSpace(index)).xyz - vec3(uCamera, 0.0, 0.0); }

void main() {
  if (gl_LocalInvocationIndex == 0u) {
    sSwept = 0u;
    sPlain = 0u;
  }
  barrier();
  int t = int(gl_GlobalInvocationID.x);
  bool valid = t < uCount;
  uint flags = 0u;
  uint corner[3];
  bool covers = true;  // may cover a pixel centre (SAMPLE_CULL)
  if (valid) {
    flags = texelFetch(uEdgeFlags, uFirst + t).r;
    uint a = 6u * uint(uFirst + t);
    vec3 p[3];
    for (int k = 0; k < 3; ++k) {
      corner[k] = adjacency[a + 2u * uint(k)];
      p[k] = cameraSpace(corner[k]);
    }
    bool inFront = p[0].z < 0.0 && p[1].z < 0.0 && p[2].z < 0.0;
    for (int k = 0; k < 3; ++k) {
      if ((flags & (16u << k)) == 0u || !inFront) continue;
      vec3 o = cameraSpace(adjacency[a + 2u * uint(k) + 1u]);
      vec3 n = cross(p[k], p[(k + 1) % 3]);
      if (dot(n, p[(k + 2) % 3]) * dot(n, o) > 0.0) flags |= 1u << k;
    }
    // Open edges and contours (bits 0-2), may be thin (bit 3), its creases (bits 4-6), which
    // bound its samples' extents where it is swept but do not make it so, and its strip.
    flags = (flags & 15u) | (((flags >> 8) & 7u) << 4) | ((flags >> 11) << 7);
#ifdef SAMPLE_CULL
    covers = mayCoverSampleOf(objectSpace(corner[0]), objectSpace(corner[1]), objectSpace(corner[2]), uWindowX,
                              uWindowY, uWindowW, uWindowTerms, uSize, uSingleSided != 0);
#endif
  }
  bool sweep = valid && (flags & 15u) != 0u;
  bool plain = valid && !sweep && covers;
  uint slot = sweep ? atomicAdd(sSwept, 1u) : plain ? atomicAdd(sPlain, 1u) : 0u;
  barrier();
  if (gl_LocalInvocationIndex == 0u) {
    sSweptBase = sSwept > 0u ? uint(uRegion) + atomicAdd(commands[5 * uCommand], 3u * sSwept) / 3u : 0u;
    if (sPlain > 0u) {
      uint p = uint(5 * (uCommand + 1));
      atomicAdd(commands[p], 3u * sPlain);
      sPlainBase = atomicAdd(commands[p + 2u], uint(-int(3u * sPlain))) / 3u - sPlain;
    }
  }
  barrier();
  if (!sweep && !plain) return;
  uint at = (sweep ? sSweptBase : sPlainBase) + slot;
  for (int k = 0; k < 3; ++k) list[3u * at + uint(k)] = corner[k];
  if (sweep) sweptFlags[at] = flags;
}
