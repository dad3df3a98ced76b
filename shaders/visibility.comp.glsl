#version 430 core
// Conservative visibility estimation (thesis 3.4.2, with the erosion of 3.3.1's heuristic): from
// depth layer k of a source camera, which source pixels no camera of the rail can see behind.
// Layer k + 1 keeps only the others. One workgroup per source row (the rail is horizontal, so
// each row is an epipolar plane and the structuring element, the rail, is a line along it):
//   1. discontinuity map: boundary x | x + 1 is a discontinuity unless the interpolator joins
//      the two pixels as one surface (joinKind 1 of epipolar.glsl; empty pixels never join). The
//      thesis thresholds against a 5-pixel mean; the join test is what decides where the
//      interpolated surface has a gap, so it is the one that cannot disagree with the views.
//      Kind-2 joins (two thin objects whose disparities differ by under a pixel) count as gaps:
//      they are drawn with a silhouette's bias.
//   2. prefix sums of the map along the row: x and x' lie on one unbroken surface exactly when
//      their sums are equal (each lane sums its chunk; the chunks' offsets live in shared memory).
//   3. reprojection by the rail's extent (the erosion): a camera at b_v sees a point behind
//      source pixel x along a ray that, in the source row, runs from x towards the side of b_v,
//      reaching 1/z = w at x + A_v w pixels, A_v = (W/2) P00 (b_v - b_s) (the focus cancels).
//      If the surface of layer k is unbroken from x to some x' with |x' - x| >= A (w(x') - w_f) + m,
//      the ray has crossed it before x', for every depth behind (the deepest, the far plane at
//      1/z = w_f, is the worst: nothing beyond it is drawn) and every camera on that side (a
//      smaller A crosses sooner). Pixel x is hidden when that holds on both sides, with A of the
//      farthest camera of each. x' starts at x + A (w(x) - w_f) + m (the thesis's reprojection
//      of x by the rail's extent, there relative to infinity) and moves on while
//      the surface comes nearer (w(x') > w(x)), which the thesis's one step would miss (a
//      surface turning towards the far cameras). m = uMargin pixels covers every point of the
//      quads at x (they reach the neighbouring pixel centres), and x' + 1 must still be on the
//      surface, so the ray crosses a join, never a silhouette's lone side (drawn with the edge
//      bias). Leaving the source image, or a gap first, means visible.
// Hidden pixels are masked for every layer behind k (layer k + 1 empty there, so nothing behind
// it is kept either: the masks accumulate as the thesis asks).
//   OCCLUDERS (depth peeling): writes layer k's depth where x stays visible, 0 where hidden, as
//     the previous depth peel.frag.glsl tests against (0 discards).
//   MASK_LAYER (single pass): empties layer k + 1 (all its textures) where layer k is empty or
//     hides it, and counts the layer's pixels removed and left. Only pixels with a fragment in
//     layer k + 1 are eroded, and a row without any is skipped (deeper layers are sparse: on the
//     main job, layer 2 has 5 % of the pixels, layer 3 0.05 %).
#define SEGMENT_SAMPLES
#include "epipolar.glsl"

// Lanes per row: on llvmpipe each SIMD group of 8 lanes is a coroutine the barriers switch
// between, and its loops run as long as its longest lane: 16 lanes of 27 pixels take the main
// job's pass 12.5 ms, 64 lanes of 7 pixels 16.2 ms (8 lanes: 12.2).
#define LANES 16
layout(local_size_x = LANES) in;

// Per row: the prefix sums of discontinuities within each lane's chunk (chunk offsets: sOffset).
layout(binding = 0, r32ui) uniform coherent uimage2D uRuns;
#ifdef MASK_LAYER
layout(binding = 4) uniform sampler2D uNextDepth;  // layer k + 1 as formed by the resolve
layout(binding = 1, r32f) uniform writeonly image2D uNextDepthOut;
layout(binding = 2, rgba16f) uniform writeonly image2D uNextColor;
layout(binding = 3, rgba16f) uniform writeonly image2D uNextNormal;
#ifdef SPECULAR
layout(binding = 4, rgba8) uniform writeonly image2D uNextSpecular;
#endif
#else
layout(binding = 1, r32f) uniform writeonly image2D uOccluders;
#endif
// Per slot (source * MAX_LAYERS + k): [3 slot] pixels of layer k masked for the layers behind
// (OCCLUDERS), [3 slot + 1] pixels of layer k + 1 removed, [3 slot + 2] left (MASK_LAYER).
layout(std430, binding = 5) buffer Counters { uint cCounts[]; };
uniform int uSlot;
uniform float uReachRight, uReachLeft;  // A of the farthest camera right / left of the source (>= 0)
uniform float uMargin;                  // pixels
uniform float uInvFar;                  // w_f = 1 / far
const int kSteps = 8;                   // reprojections while the surface comes nearer

shared uint sOffset[LANES];
shared uint sMasked, sRemoved, sLeft, sAny;

Sample segmentSample(ivec2 p) {
  Sample s;
  s.xs = float(p.x) + 0.5;
  s.z = texelFetch(uLayerDepth, p, 0).r;
  s.color = vec4(0.0);
  s.normal = texelFetch(uLayerNormal, p, 0).xyz;
  return s;
}

int chunkWidth() { return (int(uSize.x) + LANES - 1) / LANES; }  // pixels of a row each lane owns
// The run of pixel x: equal for pixels of one unbroken surface (uRuns holds the row's prefix sums
// once the chunks' offsets are added).
uint runIndex(int x, int y) { return imageLoad(uRuns, ivec2(x, y)).r; }

// Whether every point behind pixel x (depth 1/w(x) = 1/w) is hidden from the cameras on side
// `dir` (+1 right, -1 left) by the unbroken surface through x.
bool hiddenTowards(int x, int y, int dir, float reach, float w) {
  int width = int(uSize.x);
  uint run = runIndex(x, y);
  float wt = w;
  for (int i = 0; i < kSteps; ++i) {
    int r = int(ceil(reach * (wt - uInvFar) + uMargin));
    int xe = x + dir * r;
    int past = xe + dir;  // the join beyond x' must exist too
    if (past < 0 || past >= width) return false;  // the surface may end outside the image
    if (runIndex(past, y) != run) return false;   // a gap before the ray crosses
    float we = 1.0 / texelFetch(uLayerDepth, ivec2(xe, y), 0).r;
    if (reach * (we - uInvFar) + uMargin <= float(r)) return true;
    wt = we;  // the surface came nearer: the ray meets it farther out
  }
  return false;
}

void main() {
  int y = int(gl_WorkGroupID.x);
  int lane = int(gl_LocalInvocationID.x);
  int width = int(uSize.x);
  float ys = float(y) + 0.5;
  int chunk = chunkWidth();
  int x0 = min(lane * chunk, width);
  int x1 = min(x0 + chunk, width);
  if (lane == 0) {
    sMasked = 0u;
    sRemoved = 0u;
    sLeft = 0u;
    sAny = 0u;
  }
#ifdef MASK_LAYER
  barrier();
  bool any = false;
  for (int x = x0; x < x1; ++x) any = any || texelFetch(uNextDepth, ivec2(x, y), 0).r > 0.0;
  if (any) sAny = 1u;
  barrier();
  if (sAny == 0u) x1 = x0;  // nothing in this row can be removed: every lane skips its chunk
#endif

  // 1 + 2: discontinuities of the boundaries x | x + 1 in this lane's chunk, summed.
  uint sum = 0u;
  Sample cur = x0 < x1 ? fetch(ivec2(x0, y)) : Sample(0.0, 0.0, vec4(0.0), vec3(0.0));
  for (int x = x0; x < x1; ++x) {
    imageStore(uRuns, ivec2(x, y), uvec4(sum));
    bool joined = false;
    if (x + 1 < width) {
      Sample next = fetch(ivec2(x + 1, y));
      joined = joinKind(cur, next, ys) == 1;
      cur = next;
    }
    sum += joined ? 0u : 1u;
  }
  sOffset[lane] = sum;
  memoryBarrierImage();
  barrier();
  if (lane == 0) {
    uint running = 0u;
    for (int c = 0; c < LANES; ++c) {
      uint t = sOffset[c];
      sOffset[c] = running;
      running += t;
    }
  }
  barrier();
  // The chunk's offset added once here, not per lookup (a shared load and a division each).
  uint offset = sOffset[lane];
  for (int x = x0; x < x1; ++x) imageStore(uRuns, ivec2(x, y), uvec4(imageLoad(uRuns, ivec2(x, y)).r + offset));
  memoryBarrierImage();
  barrier();

  // 3: the erosion, per pixel of the chunk.
  uint masked = 0u, removed = 0u, left = 0u;
  for (int x = x0; x < x1; ++x) {
    ivec2 p = ivec2(x, y);
    float z = texelFetch(uLayerDepth, p, 0).r;
#ifdef MASK_LAYER
    if (texelFetch(uNextDepth, p, 0).r <= 0.0) continue;
    // Behind an empty pixel of layer k (masked before) nothing is kept either.
    if (z <= 0.0 || (hiddenTowards(x, y, 1, uReachRight, 1.0 / z) &&
                     hiddenTowards(x, y, -1, uReachLeft, 1.0 / z))) {
      imageStore(uNextDepthOut, p, vec4(0.0));
      imageStore(uNextColor, p, vec4(0.0));
      imageStore(uNextNormal, p, vec4(0.0));
#ifdef SPECULAR
      imageStore(uNextSpecular, p, vec4(0.0));
#endif
      ++removed;
    } else {
      ++left;
    }
#else
    bool hidden = z > 0.0 && hiddenTowards(x, y, 1, uReachRight, 1.0 / z) &&
                  hiddenTowards(x, y, -1, uReachLeft, 1.0 / z);
    masked += hidden ? 1u : 0u;
    imageStore(uOccluders, p, vec4(hidden ? 0.0 : z));
#endif
  }
  if (masked > 0u) atomicAdd(sMasked, masked);
  if (removed > 0u) atomicAdd(sRemoved, removed);
  if (left > 0u) atomicAdd(sLeft, left);
  barrier();
  if (lane == 0) {
    if (sMasked > 0u) atomicAdd(cCounts[3 * uSlot], sMasked);
    if (sRemoved > 0u) atomicAdd(cCounts[3 * uSlot + 1], sRemoved);
    if (sLeft > 0u) atomicAdd(cCounts[3 * uSlot + 2], sLeft);
  }
}
