#version 430 core
// The compute interpolator: DrawDepthLayer without the rasterizer. One workgroup owns one
// epipolar plane (one source row y, or one chunk of its views: main); within it each invocation
// owns whole view lines of that plane, so visibility is resolved with plain loads and stores (no
// atomics, no other writer).
//
// Per segment of the source row (SEGMENT pixels):
//   1. the segment's samples are loaded once: what the pixel loop and the coverage code read of
//      them in shared memory, each sample's colour into the row of uRowTexels (capture fetches
//      depths and normals from the layer), and which pixels hold one with its join kind to the
//      next pixel (sKinds);
//   2. capture (CaptureActivePixels, with the coalescing of epipolar.glsl): invocations find
//      which pixels of their blocks of EPI_COMPUTE_RUN_LIMIT start a record (recordStarts),
//      then share the records out evenly and build the quads the geometry interpolator emits
//      (its runs stop at 16 pixels, these at 32): a lone side (half a pixel plus uWiden), a
//      join to the right neighbour, or a run;
//   3. resolve: each invocation walks all quads for its views. A quad between samples a and b
//      covers, in the view with offset b_v, the pixel centres in [x_a(v), x_b(v)), with
//      x(v) = xs + (W/2) P00 (b_s - b_v) (1/z - 1/D): a 1-D span per view instead of a sliver
//      triangle. Where x_b <= x_a the quad has turned its back to the view (the geometry path
//      clips at the crossing; here the span is empty). The depth key near / (z + bias) is linear
//      along the span and, like the geometry path's vertex rows, linear in the distance from
//      the source camera; the nearest wins (GL_GREATER there).
// The colour is the linear blend of the two nearest source pixel centres inside the quad's
// pixel range at the fragment's source column (a join: its two ends; a run: its interior pixels;
// a lone side: its one pixel).
//
// With several sources, each resolves fully only the views it is nearest to (its primary
// views), and of the others only those between it and a neighbouring source (one dispatch per
// neighbour, uTouchFirst..uTouchLast). There it adds only the quads the nearer source may lack:
// those outside its frustum, surfaces it sees edge-on or from behind (a wall turning towards the middle views),
// and samples it does not hold. Where the other source's depth layers are at hand (OTHER_DEPTH:
// dual with single-pass acquisition, which keeps both sources' layers) that is asked of them
// directly (heldByOther: one of its layers has the two pixels around the moved sample joined
// as one smooth surface at its depth). Otherwise it is estimated from this layer
// alone (a 1-D occlusion test: moved into the other source's row, a nearer sample crosses over
// it; a prefix maximum of the moved columns finds them in one pass), which flags nearly every
// sample (see below). The rest the nearer source holds as well, and its samples win there
// anyway by the bias. Nor does it add anything to the other source's own view, which that
// source's first layer is exactly. This halves the work of dual and makes its source views
// exact (the geometry path's were 46-48 dB at 210x280 on the atrium).
#ifdef LINE_WORDS
#extension GL_ARB_gpu_shader_int64 : require
#endif
#define SEGMENT_SAMPLES
#include "common.glsl"
#include "epipolar.glsl"
#ifdef COVERAGE_EXTENT
#include "coverage_code.glsl"
#endif

layout(local_size_x = LOCAL_SIZE) in;

// The workgroup's control barrier. On llvmpipe a workgroup of its SIMD width (LOCKSTEP:
// ComputeInterpolator) runs as one instruction stream, every lane at once: each instruction's
// loads and stores are made for all lanes before the next, so one lane's store is there for the
// others without a barrier. A barrier() there suspends and resumes the workgroup's coroutine,
// saving and reloading what is live across it: at 5-8 a segment and 2 a row that was 8-15 % of
// the stage. A memory barrier of the workgroup is kept, so that the compiler moves no access of
// shared memory, the row texels or the quad slot across it (a segment's view loop reads the
// slot that the next segment's capture rewrites, a layer the row texels the next one rewrites).
#ifdef LOCKSTEP
void groupBarrier() { groupMemoryBarrier(); }
#else
void groupBarrier() { barrier(); }
#endif

// Loops here are tested at their end (do-while, guarded by an if where they may run no
// iteration). On llvmpipe a loop leaves only at its end, once no lane is left in it: a loop
// tested at its start runs its whole body once more, for no lane, every time it is entered
// (its gathers, its stores' loops over the lanes, its inner loops). The pixel loop alone runs
// for each quad and view; tested at their end, the loops of this file made DamagedHelmet's
// stage 13 % faster, PineTree's 16 % (docs/BENCHMARKS.md (ag)).

#if defined(SPECULAR) || defined(RESOLVE)
#ifdef LAYER_ARRAYS
layout(binding = BIND_LAYER_SPECULAR) uniform sampler2DArray uLayerSpecular;  // as epipolar.glsl's
#else
layout(binding = BIND_LAYER_SPECULAR) uniform sampler2D uLayerSpecular;
#endif
#endif


// The volume as lines, index (y * N + view) * W + x (ViewVolume::Layout::Lines), one texel of
// four 16-bit words each: the depth key quantised (0 = empty) and the colour as three halves.
// Key and colour land in one store, which is what a win costs. Images, not storage buffers: on
// llvmpipe an image load is one gather where a buffer load is a loop over the lanes.
// The key near / (z + bias) lies in [uKeyLow, 1]; quantised over that range it resolves depth to
// (far / near) / 65534 relative at the far plane. Where that is coarser than the bias resolves
// (deep rails, see ComputeInterpolator), WIDE_KEYS keeps a float key per texel beside it.
layout(binding = BIND_IMAGE_LINES, rgba16ui) uniform coherent uimageBuffer uLines;
#ifdef LINE_WORDS
// The same texels as 64-bit words, for the stores (llvmpipe; ComputeInterpolator::lineWords):
// there an image store of four 16-bit words is two loops over the lanes, one 32-bit word each,
// and a 64-bit storage-buffer store one loop. Both views are coherent, so each load sees the
// invocation's own stores.
layout(std430, binding = BIND_LINE_WORDS) coherent buffer LineWords { uint64_t lineWords[]; };
#endif
// A texel of the lines (or resolve shading's attribute lines) as its four 16-bit words.
void storeTexel(int texel, uvec4 words) {
#ifdef LINE_WORDS
  lineWords[texel] = packUint2x32(uvec2(words.x | (words.y << 16), words.z | (words.w << 16)));
#else
  imageStore(uLines, texel, words);
#endif
}
// The half nearest to colour channel f >= 0 (ties to even; +inf beyond the halves), as
// packHalf2x16 gives it. With LINE_WORDS (llvmpipe) in integer code: there packHalf2x16 is a
// software conversion of about three times the instructions. A colour is a blend of source
// colours (and a specular term), never negative, so there is no sign; below 2^-14 the sum with
// 0.5 rounds f to units of 2^-24, ties to even, in one addition (the stage -2 to -4 %).
uint halfBits(float f) {
#ifdef LINE_WORDS
  uint a = floatBitsToUint(f);
  uint normal = (a + 0x0FFFu + ((a >> 13) & 1u) - 0x38000000u) >> 13;  // exponent 127 -> 15
  uint subnormal = floatBitsToUint(f + 0.5) - 0x3F000000u;             // below 2^-14: units of 2^-24
  return a < 0x38800000u ? subnormal : min(normal, 0x7C00u);
#else
  return packHalf2x16(vec2(f, 0.0));
#endif
}
#ifdef WIDE_KEYS
layout(binding = BIND_IMAGE_KEYS, r32f) uniform coherent imageBuffer uKeys;
#endif
uniform float uKeyLow;
// The current layer's texels of the source row as the pixel loop reads them, index y * W + x: each
// pixel's colour as floats (a fragment blends two of them). An image, written by the workgroup
// that reads it (its row): an image load is one gather, a load from shared memory a loop over the
// lanes. Floats, not halves: on llvmpipe the six half-to-float conversions of a pair cost more
// than a second gather (the main job's stage -12 %). With RESOLVE, what attributesAt reads
// (sColour.xy, sFootprint) instead.
#ifdef RESOLVE
layout(binding = BIND_IMAGE_ROW_TEXELS, rgba32ui) uniform coherent uimageBuffer uRowTexels;
#else
layout(binding = BIND_IMAGE_ROW_TEXELS, rgba32f) uniform coherent imageBuffer uRowTexels;
#endif
#ifdef LINE_WORDS
// The same texels as two 64-bit words each, for the stores: one store of both is one loop over
// the lanes (a storage-buffer store loops over the lanes once, storing all its components in
// each), where the image store of four words is four.
layout(std430, binding = BIND_ROW_WORDS) coherent buffer RowWords { u64vec2 rowWords[]; };
#endif
void storeRowTexel(int texel, uvec4 words) {
#ifdef LINE_WORDS
  rowWords[texel] = u64vec2(packUint2x32(words.xy), packUint2x32(words.zw));
#elif defined(RESOLVE)
  imageStore(uRowTexels, texel, words);
#else
  imageStore(uRowTexels, texel, uintBitsToFloat(words));
#endif
}
// Records captured; quads built, and of those the ones added to the other source's views; rows
// interpolated (those not skipped below); a deeper layer's quads behind the front (FRONT_CULL).
// lackingTrimmed: the runs whose lacking part was trimmed (kLackingOnly). loopLimited: the
// workgroups that ran out of llvmpipe's loop iterations (main). slotLocks: the quad slots held
// (QUAD_TEXELS).
layout(std430, binding = BIND_COUNTERS) buffer Counters {
  uint activePixels, quadsBuilt, quadsLacking, rowsRun, frontQuads, lackingTrimmed, loopLimited;
  uint slotLocks[];
};
// The workgroup's views (gl_WorkGroupID.y of uViewChunks): every uViewChunks-th group of
// LOCAL_SIZE views of the row, from its own (the row's capture repeated per chunk).
uniform int uViewChunks;
uniform int uTwo;  // 2, unknown to the compiler (main)
// Whether this workgroup's loops have run out of llvmpipe's iterations (main): a loop of uTwo
// turns then takes one.
bool loopsRanOut() {
  int turns = 0;
  for (int t = 0; t < uTwo; ++t) ++turns;
  return turns != uTwo;
}
// Per source row the layers of its deepest pixel, from uRowBase (single-pass acquisition): a row
// where this layer (uLayerIndex) is empty is skipped whole. uRowSkip 0: no counts (peeling), or
// only rows with a sample are dispatched (uRowListed).
layout(std430, binding = BIND_ROW_LAYERS) readonly buffer RowLayers { uint rowLayers[]; };
uniform int uRowSkip, uRowBase, uLayerIndex;
#ifdef LAYER_ARRAYS
uniform int uLayerLast;    // the last layer of this dispatch
uniform int uLayerSlice0;  // the arrays' slice of layer 0
#endif
// On llvmpipe (uRowListed 1) the rows are rowList's: only those where this layer has a sample,
// dealt to its threads (ComputeInterpolator::listRows); otherwise row y is y.
layout(std430, binding = BIND_ROW_LIST) readonly buffer RowList { uint rowList[]; };
uniform int uRowListed;
// Workgroup i draws rows i uRowsPerGroup .. (i + 1) uRowsPerGroup - 1 of the uRows, one after
// another (llvmpipe: ComputeInterpolator::rowsPerGroup_; 1 on a GPU).
uniform int uRowsPerGroup, uRows;
#ifdef DEPTH_OUT
layout(std430, binding = BIND_LINE_DEPTH) writeonly buffer LineDepth { float lineDepth[]; };
#endif

uniform float uInvFocus;    // 1 / D, or 0
uniform float uSrcOffset;   // b_s
uniform float uViewOffset0; // b of view 0
uniform float uBias;        // relative depth bias per unit of normalised distance
uniform float uBiasNorm;    // 1 / (largest |b - b_s| over the rail)
uniform float uNear;
uniform float uEdgeBias;    // extra relative bias of lone sides (silhouettes) at the farthest view
uniform int uSpecularOn;
uniform int uTouchFirst, uTouchLast;      // the views this dispatch writes
uniform int uPrimaryFirst, uPrimaryLast;  // of those, the views this source is nearest to
uniform float uOtherShift;  // (W/2) P00 (b_s - b_o): column shift into the nearer other source
uniform int uHasOther;      // 0: one source, every view is primary
uniform int uOtherView;     // the view the other source renders itself (-1: none)
const float kFrustumMargin = 2.0;  // pixels: a lone side's splat reaches past its own pixel
// Below this cosine towards the other source a surface is sampled too sparsely there (or not
// at all): 0.2 is about 78 degrees from its normal.
const float kGrazing = 0.2;
uniform float uOtherOffset;  // b_o - b_s: the other source in this source's view space (x)
const int kOutside = 1 << 30;      // quad flag: outside the other source's frustum
// Quad flag: only for the other source's views, the part of a run (kOutside) around its samples
// the other source does not hold; the whole run serves this source's own views (addQuad).
const uint kLackingOnly = 1u << 31;

#if EPI_COMPUTE_RUN_LIMIT != 32
#error "a block's pixels are the 32 bits of a word (blockBits, sRecords)"
#endif
// A record makes at most two quads per pixel it owns (its own up to the next record's): a lone
// left side and one more, and a run of three pixels or more (which owns two at least) a third,
// its trimmed copy (LACKING_TRIM). Runs end at the next block's first pixel at the latest
// (uRunLimit <= EPI_COMPUTE_RUN_LIMIT), so a segment's records own its pixels alone.
const int kBlocks = SEGMENT / EPI_COMPUTE_RUN_LIMIT;
const int kQuads = 2 * SEGMENT;

// Per quad: (xs_a, 1/z_a - 1/D, xs_b, 1/z_b - 1/D); the fall of its depth keys per unit of
// normalised distance (s_a, s_b) and its source pixel range with the kOutside flag, and the
// front (FRONT_CULL). The keys at the source camera, near / z, follow from 1/z. Two loads a
// quad and view.
#ifdef QUAD_TEXELS
// On llvmpipe (ComputeInterpolator, quadTexels_) the quads are two texels each of this
// workgroup's slot of a storage buffer, read through an image: there an image load is one
// gather, where a load from shared memory is a loop over the SIMD lanes for each of its
// components (the view loop's three loads a quad and view, its index among them, were a
// quarter of atrium@3's stage). The slot holds 3 kQuads quads: capture writes the first third,
// the ordering copies them in order to the second (this source's own views) and the lacking
// ones in order to the third, so that the view loop reads its i-th quad with two gathers and no
// index. Each workgroup holds a slot while it runs (main): llvmpipe runs a workgroup to its end
// on one of its threads, so there are twice its threads (uSlots), not one a row.
layout(binding = BIND_IMAGE_QUADS, rgba32ui) uniform coherent uimageBuffer uQuads;
#ifdef LINE_WORDS
// A quad's two texels as four 64-bit words: one store, one loop over the lanes (the slot's first
// texel is even).
layout(std430, binding = BIND_QUAD_WORDS) coherent buffer QuadWords { u64vec4 quadWords[]; };
#endif
const int kSlotTexels = 6 * kQuads;
int gQuadSlot = 0;  // the slot's first texel
uvec4 quadTexel(int i, int part) { return imageLoad(uQuads, gQuadSlot + 2 * i + part); }
void storeQuad(int i, vec4 x, uvec4 k) {
#ifdef LINE_WORDS
  uvec4 b = floatBitsToUint(x);
  quadWords[(gQuadSlot >> 1) + i] = u64vec4(packUint2x32(b.xy), packUint2x32(b.zw), packUint2x32(k.xy), packUint2x32(k.zw));
#else
  imageStore(uQuads, gQuadSlot + 2 * i, floatBitsToUint(x));
  imageStore(uQuads, gQuadSlot + 2 * i + 1, k);
#endif
}
vec4 quadX(int i) { return uintBitsToFloat(quadTexel(i, 0)); }
uvec4 quadK(int i) { return quadTexel(i, 1); }
#else
shared vec4 sQuadX[kQuads];
shared uvec4 sQuadK[kQuads];
void storeQuad(int i, vec4 x, uvec4 k) {
  sQuadX[i] = x;
  sQuadK[i] = k;
}
vec4 quadX(int i) { return sQuadX[i]; }
uvec4 quadK(int i) { return sQuadK[i]; }
#endif
// Per lane, the quads of its records (captureRecords) in each list (x: this source's own views in
// the low 16 bits, the lacking ones in the high), and of those the ones behind the front
// (FRONT_CULL; y: own, lacking and all, 8 bits each): one load a lane where the ordering sums
// them.
shared uvec2 sLaneLists[LOCAL_SIZE];
#if 3 * ((SEGMENT + LOCAL_SIZE - 1) / LOCAL_SIZE) > 255
#error "a lane's quads behind the front are counted in 8 bits"
#endif
// The segment's quads in order (their indices), and of those the ones flagged kOutside: one flat
// loop per view instead of one per block (blocks hold a quad or two) and flag tests per quad.
// One array, the lacking ones from kQuads: each view reads its next quad with one load (a choice
// between two arrays is two loads on llvmpipe, both made).
#ifndef QUAD_TEXELS
shared int sOrder[2 * kQuads];
#endif
shared int sOrdered, sLackingOrdered;
// Quads behind the front are ranked by their reach only where a segment holds at most
// FRONT_RANKED of them (the ranking is quadratic, and on llvmpipe a workgroup's loops share 65535
// iterations); otherwise they stay in capture order, and a view skips each it finds hidden whole
// (EPIVOL_FRONT_ORDER=0: never ranked).
#ifndef FRONT_RANKED
#define FRONT_RANKED 64
#endif
// The segment's samples, from one pixel left of it to one right of the next block's first.
const int kSamples = SEGMENT + 3;
#if (SEGMENT + 3 + LOCAL_SIZE - 1) / LOCAL_SIZE > 96
#error "a lane notes its samples in 96 bits (main)"
#endif
// Takes the lowest set bit out of `bits` (not all zero) and returns its index.
int takeLowest(inout uvec3 bits) {
  int w = bits.x != 0u ? 0 : bits.y != 0u ? 1 : 2;
  uint word = bits[w];
  bits[w] = word & (word - 1u);
  return 32 * w + findLSB(word);
}
#ifndef OTHER_DEPTH
// The segment's depths, for the occlusion scan's moved columns (movedColumn). Elsewhere a sample's
// depth is fetched from the layer: a gather, where a shared-memory load or store is a loop over
// the lanes on llvmpipe (DamagedHelmet's stage about -2 %).
shared float sDepth[kSamples];
#endif
#if defined(SPECULAR) || defined(RESOLVE)
// Kept only where the pixel loop or the coverage code reads them; capture fetches its normals
// from the layer (a gather, where storing a vec4 to shared memory is four loops over the lanes
// on llvmpipe).
#define SHARED_NORMALS
shared vec4 sNormal[kSamples];   // xyz normal, w specular exponent (resolve: coverage code)
#endif
#ifdef RESOLVE
// Per sample: u, v unorm16; material and Lambert term (attributesAt). Source shading's pixel
// loop reads the colours from uRowTexels.
shared uvec2 sColour[kSamples];
shared uint sFootprint[kSamples];  // log2 texels per source pixel, x and y, unorm16 over the range
#endif
shared uint sActive, sQuads, sLacking, sFront, sTrimmed;
shared uint sAny;  // the segment has a sample in this layer

int gSeg0 = 0;  // first pixel of the current segment
int gRow = 0;   // y * W
// Per sample of the segment, one bit: the other source may lack it (not held by its layers, or
// hidden from it by a nearer sample of this layer). Bits, so that a run asks two words.
const int kHiddenWords = (kSamples + 31) / 32 + 1;
shared uint sHiddenBits[kHiddenWords];
void markHidden(int i) { atomicOr(sHiddenBits[i >> 5], 1u << uint(i & 31)); }
// Per sample of the segment, whether there is one and its join kind to the next (joinKind: 0, 1
// or 2) as one code in two bits, 1 + kind (0: none): found while the samples are loaded, spread
// over the lanes, where a block's walk found them one pixel after another (PineTree's capture
// kept a fifth of its lanes busy). One shared atomic a sample: on llvmpipe each is a loop over
// the lanes (a second word of occupied pixels was 2 % of DamagedHelmet's stage).
const int kKindWords = (kSamples + 15) / 16 + 1;
shared uint sKinds[kKindWords];
int kindAt(int i) { return max(int((sKinds[i >> 4] >> (2u * uint(i & 15))) & 3u) - 1, 0); }
// Bit k of v's even bits, 2 k, as bit k.
uint evenBits(uint v) {
  v &= 0x55555555u;
  v = (v | (v >> 1)) & 0x33333333u;
  v = (v | (v >> 2)) & 0x0F0F0F0Fu;
  v = (v | (v >> 4)) & 0x00FF00FFu;
  return (v | (v >> 8)) & 0x0000FFFFu;
}
// Per code of a word of sKinds, one bit: joined as one surface (code 2), or else there is a sample.
uint codeBits(uint v, bool joined) { return evenBits(joined ? (v >> 1) & ~v : v | (v >> 1)); }
// Bit k: pixel x0 + k of block `block` is joined to the next as one surface (kind 1), or else
// has a sample.
uint blockBits(int block, bool joined) {
  int w0 = 2 * block;  // samples 32 block + 1 + k
  return (codeBits(sKinds[w0], joined) >> 1) | (codeBits(sKinds[w0 + 1], joined) << 15) |
         (codeBits(sKinds[w0 + 2], joined) << 31);
}
// Per block, the pixels that start a record (CaptureActivePixels): those with a sample that no
// run before them covers.
shared uint sRecords[kBlocks];
// The marks of samples i0 .. i1 (at most 33 apart) in the words of i0 and i1, the others
// masked out (both the same word when i0 and i1 share one). Two loads, whichever case (on
// llvmpipe both sides of a branch are made).
uvec2 hiddenWords(int i0, int i1) {
  uint low = ~0u << uint(i0 & 31), high = ~0u >> uint(31 - (i1 & 31));
  int w0 = i0 >> 5, w1 = i1 >> 5;
  uint a = sHiddenBits[w0], b = sHiddenBits[w1];
  return w0 == w1 ? uvec2(a & low & high) : uvec2(a & low, b & high);
}
// Whether any sample i0 .. i1 is marked.
bool anyHidden(int i0, int i1) { return hiddenWords(i0, i1) != uvec2(0u); }
// The first and last marked sample of i0 .. i1 (some marked).
ivec2 hiddenRange(int i0, int i1) {
  uvec2 m = hiddenWords(i0, i1);
  int w0 = i0 >> 5, w1 = i1 >> 5;
  return ivec2(m.x != 0u ? 32 * w0 + findLSB(m.x) : 32 * w1 + findLSB(m.y),
               m.y != 0u ? 32 * w1 + findMSB(m.y) : 32 * w0 + findMSB(m.x));
}
shared float sCrossing;  // the scan's carry between segments: the extreme moved column so far

#if defined(FRONT_JOINS) || defined(FRONT_CULL)
// A deeper layer's quad lies behind this source's first layer, the front. Seen from a view whose
// shift is a (x(v) = xs + a (1/z - 1/D)), the ray to a point of it at source column xs, 1/z = w,
// crosses the source row at x' = xs - a (w' - w) when it has come to 1/z = w'. Where the front is
// one unbroken surface (joined pixels) from the point to some x' with
// |x' - xs| >= |a| (w_f(x') - w) + margin, the ray has passed through the front before x'
// (VisibilityEstimation's erosion, with the point's own depth in place of the far plane's): the
// point is hidden in that view and loses its depth test. With x' the front's run end (its last
// pixel with a join beyond) on the side the rays cross to, and the front joined across the whole
// quad, the test is linear along the quad: the view loop draws only the part it does not prove
// hidden. The views are the same; only depth tests that would fail are left out.
// FRONT_JOINS: the first layer's dispatch records its joins; FRONT_CULL: a deeper layer's.
layout(binding = BIND_IMAGE_JOINS, r32ui) uniform coherent uimageBuffer uJoins;
layout(binding = BIND_FRONT_DEPTH) uniform sampler2DArray uFrontDepth;
uniform int uFrontLayer;   // the front's layer in uFrontDepth
uniform int uJoinBase;     // this source's first row of join words
uniform float uFrontMargin;
// The front must lie nearer than the quad by this much relative 1/z (beyond any depth bias of
// either and the keys' quantisation) for the test to prove anything.
const float kFrontGap = 0.02;
#ifdef FRONT_CULL
// The quads behind the front, block by block: their capture indices, and the reach |shift|
// below which the front hides the whole of each (frontReach) with its low two bits replaced by
// the lists it is in (1: this source's own views, 2: the lacking ones). The ordering puts them
// after the others, by that reach, so that a view stops at the first one it finds hidden whole:
// every one after it is hidden too.
shared uint sFrontAt[kQuads], sFrontKey[kQuads];
#endif
int gFrontDir = 1;  // the side the rays of this dispatch's views cross to (+1: right, a < 0)
uint gFront = 0u;   // frontOf the record being built, for each of its quads
int joinWords() { return (int(uSize.x) + 31) / 32; }  // a word per block of a row
int joinRow(int y) { return (uJoinBase + y) * joinWords(); }
float frontW(int x, int y) {
  float z = texelFetch(uFrontDepth, ivec3(x, y, uFrontLayer), 0).r;
  return z > 0.0 ? 1.0 / z : 0.0;
}
// The front's run end on side gFrontDir of the quad over source pixels pa .. pb of row y, as
// xe + 1 in the low 16 bits and its 1/z (rounded up) as a half in the high ones; 0 where the
// front is not joined across the quad or not nearer than it by kFrontGap (wa, wb: the quad's
// 1/z at its ends).
uint frontOf(int pa, int pb, int y, float wa, float wb) {
  int row = joinRow(y), words = joinWords();
  int end = -1;
  if (gFrontDir > 0) {  // the first boundary at or right of pa that is not joined
    // Two words at most: a run found longer is taken to end there (which proves less).
    int last = min((pa >> 5) + 1, words - 1);
    int k = pa >> 5;
    do {
      uint open = ~imageLoad(uJoins, row + k).r & (k == (pa >> 5) ? ~0u << uint(pa & 31) : ~0u);
      if (open != 0u) end = k * 32 + findLSB(open);
    } while (end < 0 && ++k <= last);
    if (end < 0) end = last * 32 + 31;
    if (end < pb) return 0u;
  } else {  // the first boundary at or left of pb - 1 that is not joined, the pixel after it
    end = max(((pb - 1) >> 5) - 1, 0) * 32;
    int k = (pb - 1) >> 5;
    if (pb > 0) do {
      uint open = ~imageLoad(uJoins, row + k).r & (k == ((pb - 1) >> 5) ? ~0u >> uint(31 - ((pb - 1) & 31)) : ~0u);
      if (open != 0u) {
        end = k * 32 + findMSB(open) + 1;
        break;
      }
    } while (--k >= max(((pb - 1) >> 5) - 1, 0));
    if (end > pa) return 0u;
  }
  int xe = end - gFrontDir;  // the join beyond x' must exist too
  if (xe < 0 || xe >= int(uSize.x)) return 0u;
  float we = frontW(xe, y), g = 1.0 + kFrontGap;
  if (we < wa * g || we < wb * g || frontW(pa, y) < wa * g || frontW(pb, y) < wb * g) return 0u;
  // Worth its test in the view loop only if it hides an end of the quad from two views or more
  // (|a| grows by (W/2) P00 |b(v + 1) - b(v)| from one view to the next).
  float xs = gFrontDir > 0 ? float(pa) + 0.5 : float(pb) + 0.5, ws = gFrontDir > 0 ? wa : wb;
  float viewStep = abs(0.5 * uSize.x * uP00 * uViewStep);
  if (float(gFrontDir) * (float(xe) + 0.5 - xs) - uFrontMargin < 2.0 * viewStep * (we - ws)) return 0u;
  return uint(xe + 1) | (packHalf2x16(vec2(we * 1.001, 0.0)) << 16);
}
#endif
#ifdef FRONT_CULL
// The view loop's test, at a point of a quad (source column xs, 1/z - 1/D = w) seen with reach
// |shift| r: hidden where frontSlack(xs) - r frontGap(w) > 0, with the front's run end and
// depth (xe, we) = frontEnd(frontOf) (pixel centre, 1/z).
vec2 frontEnd(uint front) { return vec2(float(front & 0xFFFFu) - 0.5, unpackHalf2x16(front >> 16).x); }
float frontSlack(float xe, float xs) { return float(gFrontDir) * (xe - xs) - uFrontMargin; }
float frontGap(float we, float w) { return we - w - uInvFocus; }
// The reach below which the front hides the whole of quad x, the test holding at both its ends
// (negative: no such view).
float frontReach(vec4 x, uint front) {
  vec2 e = frontEnd(front);
  return min(frontSlack(e.x, x.x) / frontGap(e.y, x.y), frontSlack(e.x, x.z) / frontGap(e.y, x.w));
}
#endif

int sampleIndex(int x) { return x - gSeg0 + 1; }

#ifdef OTHER_DEPTH
// The other source's depth and normal layers: layers uOtherBase .. uOtherBase + uOtherLayers - 1
// of the arrays; uOtherSrcShift is its uSrcShift.
layout(binding = BIND_OTHER_DEPTH) uniform sampler2DArray uOtherDepth;
layout(binding = BIND_OTHER_NORMAL) uniform sampler2DArray uOtherNormal;
uniform int uOtherBase, uOtherLayers;
uniform float uOtherSrcShift;
const float kHeldDepth = 5e-3;  // relative 1/z a held sample may lie outside the pair's range
// Pixels of disparity over the rail by which the other source's surface between the pair may
// miss the sample: its chord there (1/z linear between their centres) then stands in for it in
// every view as a coalesced run stands in for its pixels (runEnd's tolerance).
const float kHeldChord = 0.25;
// Least cosine between the pair's normals (60 degrees): beyond it they straddle a crease, whose
// faces do not blend.
const float kHeldCrease = 0.5;
Sample otherSample(int x, int y, int k, float z) {
  Sample s;
  s.xs = float(x) + 0.5;
  s.z = z;
  s.normal = texelFetch(uOtherNormal, ivec3(x, y, uOtherBase + k), 0).xyz;
  return s;
}
// Whether the other source holds the sample at column x of row y (depth z) as well as this one
// does: moved into the other source's row (column o), the two pixel centres around o are one
// surface in one of its layers (joined as one surface, as its capture would join them) whose
// chord passes through the sample, within kHeldChord pixels of disparity, and whose normals do
// not turn past kHeldCrease: across a crease the chord lies off the surface and blends two
// faces. The chord carries the test: interpolated vertex normals turn by more than 26 degrees
// between neighbouring pixels without a crease, and with that as the test (until ee4c644) a
// quarter of DamagedHelmet's quads were added to the other source's views for it alone
// (BENCHMARKS (ad)). Outside its frustum nothing is held.
bool heldByOther(int x, int y, float z) {
  float o = float(x) + 0.5 + uOtherShift * (1.0 / z - uInvFocus);
  int c0 = int(floor(o - 0.5));
  if (c0 < 0 || c0 + 1 >= int(uSize.x)) return false;
  float iz = 1.0 / z, tol = kHeldDepth * iz, ys = float(y) + 0.5;
  // The first layer whose pair brackets the sample's depth; only its pair is then tested (after
  // the loop: on llvmpipe a loop's body runs whole in every pass that any lane makes).
  int k = 0, found = -1;
  float za = 0.0, zb = 0.0;
  if (k < uOtherLayers) do {
    za = texelFetch(uOtherDepth, ivec3(c0, y, uOtherBase + k), 0).r;
    zb = texelFetch(uOtherDepth, ivec3(c0 + 1, y, uOtherBase + k), 0).r;
    if (za <= 0.0 && zb <= 0.0) break;  // deeper layers are empty here too
    if (za > 0.0 && zb > 0.0 && iz >= min(1.0 / za, 1.0 / zb) - tol && iz <= max(1.0 / za, 1.0 / zb) + tol) {
      found = k;
      break;
    }
  } while (++k < uOtherLayers);
  if (found < 0) return false;
  float wa = 1.0 / za, wb = 1.0 / zb;
  Sample a = otherSample(c0, y, found, za), b = otherSample(c0 + 1, y, found, zb);
  float chord = mix(wa, wb, clamp(o - float(c0) - 0.5, 0.0, 1.0));
  return surfaceJoin(a, b, ys, uOtherSrcShift) == 1 && abs(iz - chord) * disparityScale() <= kHeldChord &&
         dot(a.normal, b.normal) > kHeldCrease;
}
#endif

#ifdef SPEC_PIECEWISE
// Piecewise specular (thesis 3.5, listings 3.15-3.17; epipolar/SpecularSplits.h is the same on the
// CPU, tested there). Each sample's Blinn-Phong lobe is evaluated once per layer at both ends of
// the rail and at SPEC_SPLITS positions between them, one of them at the view nearest the peak of
// its highlight (where its reflected light ray comes nearest the rail), and interpolated linearly
// along the rail in between, as the thesis's split quads let the rasterizer do. Across the source
// row the value is blended between the two nearest samples as the colour is, so a coalesced run
// keeps its samples' highlights (the thesis could not combine the two).
const int kSpecPoints = SPEC_SPLITS + 2;
const int kSpecWords = (kSpecPoints + 1) / 2;
shared uint sSpec[kSamples * kSpecWords];  // the lobe at each position, two halves a word
// Specular colour x light colour as three halves; the peak view + 1 (0: none) in the top 16 bits.
shared uvec2 sSpecColour[kSamples];

// The peak's index among the positions: round(t_peak (splits + 1)) in 1..splits.
int specPeakIndex(float tp) { return clamp(int(floor(tp * float(SPEC_SPLITS + 1) + 0.5)), 1, SPEC_SPLITS); }

// Position k (0..SPEC_SPLITS + 1) on the rail, t in [0, 1], for a sample whose peak is `peak`.
float specPosition(int peak, int k) {
  const int pieces = SPEC_SPLITS + 1;
  if (peak < 0) return float(k) / float(pieces);
  float tp = float(peak) / float(uViews - 1);
  int c = specPeakIndex(tp);
  if (k <= c) return tp * float(k) / float(c);
  return tp + (1.0 - tp) * float(k - c) / float(pieces - c);
}

// The lobes of sample i (source pixel p at view-space position pos, normal n, exponent e).
void prepareSpecular(int i, ivec2 p, vec3 pos, vec3 n, float e) {
  vec3 c = layerFetch(uLayerSpecular, p).rgb * uLightColor;
  int peak = -1;
  float nl = dot(n, uLightDir);
  if (nl > 0.0 && uViews >= 3 && uViewStep != 0.0) {
    vec3 r = 2.0 * nl * n - uLightDir;  // the reflected light ray
    float q = pos.y * pos.y + pos.z * pos.z;
    float towards = -(r.y * pos.y + r.z * pos.z);
    if (towards > 1e-12 * sqrt(q)) {
      float b = r.x * q / towards + uSrcOffset + pos.x;
      float v = floor((b - uViewOffset0) / uViewStep + 0.5);
      if (v >= 1.0 && v <= float(uViews - 2)) peak = int(v);
    }
  }
  sSpecColour[i] = uvec2(packHalf2x16(c.rg), packHalf2x16(vec2(c.b, 0.0)) | (uint(peak + 1) << 16));
  float span = uViewStep * float(uViews - 1);
  for (int k = 0; k < kSpecPoints; k += 2) {
    vec2 lobes = vec2(0.0);
    for (int j = 0; j < 2 && k + j < kSpecPoints; ++j) {
      float b = uViewOffset0 + specPosition(peak, k + j) * span;
      lobes[j] = specularLobe(e, n, pos + vec3(uSrcOffset - b, 0.0, 0.0));
    }
    sSpec[i * kSpecWords + k / 2] = packHalf2x16(lobes);
  }
}

float specLobe(int i, int k) {
  vec2 w = unpackHalf2x16(sSpec[i * kSpecWords + k / 2]);
  return (k & 1) == 0 ? w.x : w.y;
}

// Sample i's specular term at rail position tv (view / (N - 1)): linear between the positions
// around tv.
vec3 specularAt(int i, float tv) {
  const int pieces = SPEC_SPLITS + 1;
  uvec2 c = sSpecColour[i];
  int peak = int(c.y >> 16) - 1;
  int k;
  float s;
  if (peak < 0) {
    s = tv * float(pieces);
    k = min(int(s), pieces - 1);
  } else {
    float tp = float(peak) / float(uViews - 1);
    int ci = specPeakIndex(tp);
    if (tv <= tp) {
      s = tv * float(ci) / tp;
      k = min(int(s), ci - 1);
    } else {
      s = float(ci) + (tv - tp) * float(pieces - ci) / (1.0 - tp);
      k = min(int(s), pieces - 1);
    }
  }
  float lobe = mix(specLobe(i, k), specLobe(i, k + 1), clamp(s - float(k), 0.0, 1.0));
  return vec3(unpackHalf2x16(c.x), unpackHalf2x16(c.y).x) * lobe;
}
#endif
#ifndef OTHER_DEPTH
shared float sChunkMax[LOCAL_SIZE];
// Scan position k of the segment moved into the other source's row, negated when the scan runs
// leftward, so that a nearer sample crossing over is always a larger value; empty: -3e38.
float movedColumn(bool rightward, int k, int segW) {
  int x = rightward ? gSeg0 + k : gSeg0 + segW - 1 - k;
  float z = sDepth[sampleIndex(x)];
  if (z <= 0.0) return -3.0e38;
  float o = float(x) + 0.5 + uOtherShift * (1.0 / z - uInvFocus);
  return rightward ? o : -o;
}
#endif

// The sample of source pixel x from its texels: what joins and quads read of it. Fragments take
// their colour from uRowTexels; with coverage extent the alpha is the sample's code (codeOf),
// fetched with the sample (a fetch of the layer where it was two shared-memory loads, each a
// loop over the lanes, for every join test).
Sample layerSample(int x, float z, vec4 normal, vec4 colour) {
  Sample s;
  s.xs = float(x) + 0.5;
  s.z = z;
  s.color = vec4(0.0);
  s.normal = normal.xyz;
#ifdef RESOLVE
  s.color.a = normal.w;  // resolve shading's layers keep the code there
#elif defined(COVERAGE_EXTENT)
  s.color.a = colour.a;
#endif
  return s;
}
// Only what layerSample reads of the colour.
vec4 codeTexel(ivec2 p) {
#if defined(COVERAGE_EXTENT) && !defined(RESOLVE)
  return layerFetch(uLayerColor, p);
#else
  return vec4(0.0);
#endif
}
Sample segmentSample(ivec2 p) {
#ifdef SHARED_NORMALS
  vec4 n = sNormal[sampleIndex(p.x)];
#else
  vec4 n = layerFetch(uLayerNormal, p);
#endif
  return layerSample(p.x, layerFetch(uLayerDepth, p).r, n, codeTexel(p));
}

int gQuadBase = 0, gCount = 0, gOutside = 0, gFronted = 0, gTrimmed = 0;
int gFronts = 0, gFrontOwn = 0, gFrontLacking = 0;  // of the lane's quads, those behind the front (FRONT_CULL)
float gYs = 0.0;  // the source row's centre
uniform float uWiden;       // how much wider than half a pixel a lone side is

void addQuad(Sample a, Sample b, int pa, int pb, float edge, float slope) {
  // The bias at the farthest view (normalised distance 1), as the geometry path's end vertex: a
  // depth, relative to the sample's (uBias, uEdgeBias) plus its slope, so in the scene's units.
  float kA = (uBias + edge * uEdgeBias) * a.z + slope;
  float kB = (uBias + edge * uEdgeBias) * b.z + slope;
  float farA = uNear / (a.z + clamp(kA, -0.5 * a.z, a.z));
  float farB = uNear / (b.z + clamp(kB, -0.5 * b.z, b.z));
  int i = gQuadBase + gCount;
  vec4 x = vec4(a.xs, 1.0 / a.z - uInvFocus, b.xs, 1.0 / b.z - uInvFocus);
  int pixels = pa | (pb << 15);
  // Outside the other source's frustum: it cannot hold this part of the surface.
  float oa = a.xs + uOtherShift * (1.0 / a.z - uInvFocus);
  float ob = b.xs + uOtherShift * (1.0 / b.z - uInvFocus);
  vec3 pa3 = sourcePosition(a.xs, gYs, a.z), pb3 = sourcePosition(b.xs, gYs, b.z);
  vec3 toOther = vec3(uOtherOffset, 0.0, 0.0);
  float facing = min(dot(a.normal, normalize(toOther - pa3)), dot(b.normal, normalize(toOther - pb3)));
  bool beyond = min(oa, ob) < kFrustumMargin || max(oa, ob) > uSize.x - kFrustumMargin || facing < kGrazing;
  bool outside = uHasOther != 0 && (beyond || anyHidden(sampleIndex(pa), sampleIndex(pb)));
  uint front = 0u;
#ifdef FRONT_CULL
  front = gFront;
  gFronted += front != 0u ? 1 : 0;
#endif
  float sA = uNear / a.z - farA, sB = uNear / b.z - farB;
  uvec4 k = uvec4(floatBitsToUint(sA), floatBitsToUint(sB), uint(pixels | (outside ? kOutside : 0)), front);
  // A run lacking only because some of its samples are not held gives the other source's views
  // only the part between the samples around those (a pair of neighbours is held where both
  // samples are): the same quad over a shorter range, linear in the same parameter (LACKING_TRIM,
  // counter epipolar_lacking_trimmed; EPIVOL_LACKING_TRIM=0 draws the whole run). Not with
  // coverage extent, whose samples may cover part of their pixel only (PineTree's holes +0.015
  // points with it).
  vec4 xt = x;
  uvec4 kt = k;
  bool trim = false;
#if defined(LACKING_TRIM) && !defined(COVERAGE_EXTENT)
  if (outside && !beyond && pb - pa >= 2) {  // lacking only for hidden samples
    ivec2 hiddenPixels = hiddenRange(sampleIndex(pa), sampleIndex(pb)) + (gSeg0 - 1);
    int sa = max(pa, hiddenPixels.x - 1), sb = min(pb, hiddenPixels.y + 1);
    trim = sa > pa || sb < pb;
    float t0 = clamp((float(sa) + 0.5 - a.xs) / (b.xs - a.xs), 0.0, 1.0);
    float t1 = clamp((float(sb) + 0.5 - a.xs) / (b.xs - a.xs), 0.0, 1.0);
    xt = vec4(mix(x.x, x.z, t0), mix(x.y, x.w, t0), mix(x.x, x.z, t1), mix(x.y, x.w, t1));
    kt = uvec4(floatBitsToUint(mix(sA, sB, t0)), floatBitsToUint(mix(sA, sB, t1)), k.z | kLackingOnly, front);
  }
#endif
  if (trim) k.z &= ~uint(kOutside);
  // One call site, one or two quads (on llvmpipe every call site runs, whatever its branch).
  int j = 0;
  do storeQuad(i + j, j == 0 ? x : xt, j == 0 ? k : kt);
  while (++j < (trim ? 2 : 1));
#ifdef FRONT_CULL
  if (front != 0u) {
    gFronts += trim ? 2 : 1;
    gFrontOwn += 1;
    gFrontLacking += outside ? 1 : 0;
  }
#endif
  gOutside += outside ? 1 : 0;
  gCount += trim ? 2 : 1;
  gTrimmed += trim ? 1 : 0;
}

// The quads of the record starting at source pixel x (stride = pixels its run spans), as
// interpolate.geom.glsl emits them.
#ifdef COVERAGE_EXTENT
// Coverage extent (coverage.geom.glsl, source_sample.glsl, coverage_code.glsl): the part [lo,
// hi] of its pixel a sample's surface covers, from the colour's alpha; none recorded for an
// ordinary sample (the whole pixel, and lone sides half a pixel plus uWiden as before).
CoverageExtent codeOf(Sample s) { return decodeCoverage(s.color.a); }
// A crease ends a lone side but not a join: the next face goes on from it.
bool coverageApart(Sample ls, Sample rs, bool oneSurface) {
  CoverageExtent l = codeOf(ls), r = codeOf(rs);
  bool contiguous = coverageJoinSpan(l).y >= 1.0 && coverageJoinSpan(r).x <= 0.0;
  return !contiguous && (!oneSurface || l.band || r.band);
}
// Where a quad of the sample at x starts or ends: its centre, moved into its extent e.
float anchorIn(int x, CoverageExtent e) { return clamp(float(x) + 0.5, float(x) + e.span.x, float(x) + e.span.y); }
#endif

// The quads of the record at pixel x (sample c): joined to the pixel before it by kind `left`
// (that pixel's depth: leftZ) and to the next by kind `right` (its depth: rightZ); its run, its
// join or its lone right side ends at pixel `last` (x for a lone side), whose sample is `end`.
void buildQuads(int x, int y, Sample c, int left, float leftZ, int right, float rightZ, Sample end, int last) {
  bool joinLeft = left != 0, joinRight = right != 0;
  float slope = max(joinLeft ? abs(c.z - leftZ) : 0.0, joinRight ? abs(rightZ - c.z) : 0.0);
  float loneLeft = c.xs - 0.5 - uWiden, loneRight = c.xs + 0.5 + uWiden;
#ifdef COVERAGE_EXTENT
  // A thin sample's quads end at its extent: lone sides span exactly it, and a join between two
  // samples of one thin strip meets where the strip crosses their common pixel edge.
  CoverageExtent extent = codeOf(c);
  if (extent.recorded) {
    loneLeft = float(x) + extent.span.x;
    loneRight = float(x) + extent.span.y;
  }
  c.xs = anchorIn(x, extent);
  end.xs = anchorIn(last, codeOf(end));
#endif
  // Its lone left side (below), then its run, its join to the right neighbour or its lone
  // right side, from c to `end`, in one call: on llvmpipe every call site runs, whichever branch
  // its lanes take. Only a join that is not one surface (kind 2) is biased as a silhouette.
  if (!joinRight) end.xs = loneRight;
  float lone = right == 1 ? 0.0 : 1.0;
#ifdef FRONT_CULL
  // The record's quads lie within x .. last: one front for all of them.
  gFront = frontOf(x, last, y, 1.0 / c.z, 1.0 / end.z);
#endif
  // An isolated sample (joined to neither neighbour) is one quad from its lone left side to its
  // lone right one: both halves have its depth and the silhouette bias, so the texels are those
  // of the two halves, and the span is never empty where a half-pixel side often is (PineTree's
  // foliage: a fifth of its quads; the stage -6 %, docs/BENCHMARKS.md (al)).
  Sample edge = c;
  edge.xs = loneLeft;
  bool isolated = !joinLeft && !joinRight;
#ifdef ISOLATED_HALVES
  isolated = false;  // tests: the two halves apart (EPIVOL_ISOLATED_QUADS=0)
#endif
  if (!joinLeft && !isolated) addQuad(edge, c, x, x, 1.0, slope);
  addQuad(isolated ? edge : c, end, x, last, lone, slope);
}

// Bits k .. 31 of a block's word (none for k >= 32: a shift by 32 is undefined).
uint bitsFrom(int k) { return k >= 32 ? 0u : ~0u << uint(k); }
// The pixels strictly inside the run s .. e, as bits of the block from x0.
uint insideRun(int s, int e, int x0) { return bitsFrom(s - x0 + 1) & ~bitsFrom(e - x0); }
// CaptureActivePixels, first for one block: which of its pixels start a record (sRecords), from
// the join kinds (sKinds) and the chord test along its chains of joined pixels (coalescing,
// epipolar.glsl). One lane a block, but only a depth fetch a joined pixel; the records' quads
// are built spread over the lanes (captureRecords).
void recordStarts(int block, int x0, int y) {
  uint joined = blockBits(block, true);
  uint covered = 0u;  // pixels inside a run: they start no record
  uint chains = joined & ~(joined << 1);  // where a chain of joined pixels starts
  int end = min(int(uSize.x) - 1, x0 + EPI_COMPUTE_RUN_LIMIT);  // the block's runs end here at the latest
  float tol = chordTolerance();
  if (chains != 0u) do {
    // Along the chain, run after run: a run ends where the chord test fails or at its limit, and
    // the next starts at its last pixel.
    int s = x0 + findLSB(chains), e = s, limit = runLimit(s);
    float w = 1.0 / layerFetch(uLayerDepth, ivec2(s, y)).r;  // 1/z at e
    Chord chord = chordFrom(w);
    do {
      float next = 1.0 / layerFetch(uLayerDepth, ivec2(e + 1, y)).r;
      if (e >= limit || !chordTakes(chord, e + 1 - s, next, tol)) {
        covered |= insideRun(s, e, x0);
        s = e;
        chord = chordFrom(w);
        // As runEnd would start it (its first step fails only for a 1/z out of range: then the
        // next record starts at e + 1).
        if (!chordTakes(chord, 1, next, tol)) {
          s = e + 1;
          chord = chordFrom(next);
        }
        limit = runLimit(s);
      }
      w = next;
    } while (++e < end && (joined & (1u << uint(e - x0))) != 0u);
    covered |= insideRun(s, e, x0);
    chains &= bitsFrom(e - x0);
  } while (chains != 0u);
  sRecords[block] = blockBits(block, false) & ~covered;
#ifdef FRONT_JOINS
  // The first layer's joins (kind 1), for the deeper layers' front test.
  imageStore(uJoins, joinRow(y) + (x0 >> 5), uvec4(joined));
#endif
}

// The n-th set bit (from 0) of a word that has more than n.
int nthBit(uint word, int n) {
  int at = 0, width = 16;
  do {
    int low = bitCount(bitfieldExtract(word, at, width));
    if (n >= low) {
      n -= low;
      at += width;
    }
  } while ((width >>= 1) > 0);
  return at;
}

// The quads of the record at pixel s, the next record starting at pixel `next`: a record joined
// to the next pixel as one surface (kind 1) is a run to it (the pixels between are inside it;
// with none between, its quad is the join's). Two fetches of a sample and two of a depth, where
// its neighbours' samples are not needed whole.
void captureRecord(int s, int next, int y) {
  int w = int(uSize.x), i = sampleIndex(s);
  int right = kindAt(i), left = kindAt(i - 1);
  int last = right == 1 ? next : right == 2 ? s + 1 : s;
  float leftZ = layerFetch(uLayerDepth, ivec2(max(s - 1, 0), y)).r;
  float rightZ = layerFetch(uLayerDepth, ivec2(min(s + 1, w - 1), y)).r;
  buildQuads(s, y, fetch(ivec2(s, y)), left, leftZ, right, rightZ, fetch(ivec2(last, y)), last);
}

// CaptureActivePixels, then for the segment's records (sRecords): lane `lane` takes its share
// of them, in order, and builds their quads from slot 2 (s0 - gSeg0) on, s0 its first record's
// pixel (a lane's records own the pixels from s0 to the next lane's first). One block a lane, the
// lanes waited for the busiest: 19 % of PineTree's capture passes had a lane at work, 28 % of
// DamagedHelmet's.
void captureRecords(int lane, int blocks, int segW, int y) {
  gCount = 0;
  gOutside = 0;
  gFronted = 0;
  gTrimmed = 0;
#ifdef FRONT_CULL
  gFronts = 0;
  gFrontOwn = 0;
  gFrontLacking = 0;
#endif
  int total = 0, c = 0;
  do total += bitCount(sRecords[c]); while (++c < blocks);
  int r0 = lane * total / LOCAL_SIZE, r1 = (lane + 1) * total / LOCAL_SIZE;
  gQuadBase = 0;
  if (r0 < r1) {
    // The block of record r0, and its records from r0 on.
    int block = 0, before = 0;
    uint rest = sRecords[0];
    if (before + bitCount(rest) <= r0) do {
      before += bitCount(rest);
      rest = sRecords[++block];
    } while (before + bitCount(rest) <= r0);
    rest &= ~0u << uint(nthBit(rest, r0 - before));
    int s = gSeg0 + EPI_COMPUTE_RUN_LIMIT * block + findLSB(rest);
    rest &= rest - 1u;
    gQuadBase = 2 * (s - gSeg0);
    int r = r0;
    do {
      if (rest == 0u && block + 1 < blocks) do rest = sRecords[++block]; while (rest == 0u && block + 1 < blocks);
      // A run of the segment's last record may end at the next segment's first pixel.
      int next = rest != 0u ? gSeg0 + EPI_COMPUTE_RUN_LIMIT * block + findLSB(rest) : gSeg0 + segW;
      rest &= rest - 1u;
      captureRecord(s, next, y);
      s = next;
    } while (++r < r1);
  }
  uint fronts = 0u;
#ifdef FRONT_CULL
  fronts = uint(gFrontOwn) | (uint(gFrontLacking) << 8) | (uint(gFronts) << 16);
#endif
  sLaneLists[lane] = uvec2(uint(gCount - gTrimmed - gFrontOwn) | (uint(gOutside - gFrontLacking) << 16), fronts);
  if (r1 > r0) atomicAdd(sActive, uint(r1 - r0));
#ifdef FRONT_CULL
  if (gFronted > 0) atomicAdd(sFront, uint(gFronted));
#endif
  if (uHasOther != 0 && gCount > 0) {
    atomicAdd(sQuads, uint(gCount - gTrimmed));
    if (gTrimmed > 0) atomicAdd(sTrimmed, uint(gTrimmed));
    atomicAdd(sLacking, uint(gOutside));
  }
}

// The source sample left of a fragment at source column xs within the quad's pixels pa .. pb
// (in sx), and the weight of the one right of it.
float sourceBlend(float xs, int pa, int pb, out int sx) {
  float fx = clamp(xs - 0.5, float(pa), float(pb));
  sx = int(fx);
  return fx - float(sx);
}

vec3 colourAt(float xs, int pixels) {
  int x, pb = (pixels >> 15) & 0x7FFF;
  float t = sourceBlend(xs, pixels & 0x7FFF, pb, x);
  // At x == pb, t is 0 and the pixel's own colour is taken.
  vec3 a = imageLoad(uRowTexels, gRow + x).rgb, b = imageLoad(uRowTexels, gRow + min(x + 1, pb)).rgb;
  return mix(a, b, t);
}

#ifdef RESOLVE
// Resolve shading: what an output texel is shaded from (epipolar/ResolveShading.h), blended
// between two source samples as the colour is otherwise. Texture coordinates wrap (they are
// fract()ed at the source), so the blend takes the shorter way round; across a change of
// material the nearer sample gives both; the Lambert term is blended as source shading's colour.
// One texel (ResolveShading.h): u and v in 14 bits each, material << NDL_BITS | n.l in
// NDL_BITS, and the level of detail in 8 bits (1/16 levels) in the words' spare bits. The level
// is the source's texel footprint along y or, if larger, along x stretched by how much wider the
// quad is in this view than at the source (logStretch, log2).
struct Attributes {
  vec2 uv;
  uint material;
  float ndl;
  vec2 footprint;  // log2 texels per source pixel along x, y
};
const float kFootprintLow = -24.0, kFootprintRange = 32.0;  // as source_sample.glsl stores it
Attributes attributesOf(uvec3 c) {
  vec2 f = unpackUnorm2x16(c.z) * kFootprintRange + kFootprintLow;
  return Attributes(unpackUnorm2x16(c.x), c.y & 0xFFFFu, float(c.y >> 16) * (1.0 / 65535.0), f);
}
Attributes attributesAt(int i) { return attributesOf(uvec3(sColour[i], sFootprint[i])); }
// Those of source pixel x, from uRowTexels (the pixel loop).
Attributes attributesAtPixel(int x) { return attributesOf(imageLoad(uRowTexels, gRow + x).xyz); }
const uint kNdlMax = (1u << NDL_BITS) - 1u;
void storeAttributes(int texel, uint key, Attributes a, Attributes b, float t, float logStretch) {
  vec2 uv, footprint;
  uint material;
  vec2 d = b.uv - a.uv;
  d -= round(d);
  // A step of more than four times the coordinates' own change per pixel is a UV seam (atlas
  // islands meeting along an edge), not a continuing texture: blending across it would sample
  // whatever lies between the islands.
  bool seam = length(d) > 4.0 * exp2(max(max(a.footprint.x, b.footprint.x), max(a.footprint.y, b.footprint.y)));
  if (a.material == b.material && !seam) {
    uv = fract(a.uv + t * d);
    material = a.material;
    footprint = mix(a.footprint, b.footprint, t);
  } else {
    bool nearA = t < 0.5;
    uv = nearA ? a.uv : b.uv;
    material = nearA ? a.material : b.material;
    footprint = nearA ? a.footprint : b.footprint;
  }
  float ndl = mix(a.ndl, b.ndl, t);
  uvec2 uvq = uvec2(uv * 16384.0 + 0.5) & 16383u;  // wraps: 1.0 is 0
  // Texture units, over [-16, 0) (the resolve pass adds log2 of the texture's size).
  uint lod = uint(clamp((max(footprint.x + logStretch, footprint.y) + 16.0) * 16.0 + 0.5, 0.0, 255.0));
  storeTexel(texel, uvec4(key, (uvq.x << 2) | (lod >> 6), (uvq.y << 2) | ((lod >> 4) & 3u),
                          ((lod & 15u) << 12) | (material << NDL_BITS) | uint(ndl * float(kNdlMax) + 0.5)));
}
#endif

// The segment's quads in order, and of those the ones flagged kOutside (the lacking ones), for
// the view loop: their indices (sOrder), or with QUAD_TEXELS the quads themselves. Behind the
// front (FRONT_CULL), each list holds first the quads the front hides from no view, in order,
// then the others by the reach below which it hides them whole (ties in order): a view stops at
// the first of those it finds hidden whole.
void placeQuad(int k, bool own, bool lacking, int at, int lackingAt) {
#ifdef QUAD_TEXELS
  vec4 x = quadX(k);
  uvec4 q = quadK(k);
  if (own) storeQuad(kQuads + at, x, q);
  if (lacking) storeQuad(2 * kQuads + lackingAt, x, q);
#else
  if (own) sOrder[at] = k;
  if (lacking) sOrder[kQuads + lackingAt] = k;
#endif
}
// A lane's quads in each list (own, lacking) and of those behind the front (own, lacking, all).
ivec2 listsOf(uvec2 n) { return ivec2(n.x & 0xFFFFu, n.x >> 16); }
ivec3 behindOf(uvec2 n) { return ivec3(n.y & 0xFFu, (n.y >> 8) & 0xFFu, n.y >> 16); }
// Returns whether the quads behind the front were ranked (the same on every lane).
bool orderQuads(int lane) {
  // How many quads each list holds, those behind the front apart.
  int own = 0, lacking = 0, frontOwn = 0, frontLacking = 0, fronts = 0;
  int c = 0;
  do {
    uvec2 n = sLaneLists[c];
    own += listsOf(n).x;
    lacking += listsOf(n).y;
    frontOwn += behindOf(n).x;
    frontLacking += behindOf(n).y;
    fronts += behindOf(n).z;
  } while (++c < LOCAL_SIZE);
  bool ranked = fronts <= FRONT_RANKED;
  {
    int at = 0, lackingAt = 0, frontAt = 0;  // where this lane's quads go
    c = 0;
    if (lane > 0) do {
      uvec2 n = sLaneLists[c];
      at += listsOf(n).x + (ranked ? 0 : behindOf(n).x);
      lackingAt += listsOf(n).y + (ranked ? 0 : behindOf(n).y);
      frontAt += behindOf(n).z;
    } while (++c < lane);
    int k = gQuadBase, last = k + gCount;  // captureRecords' (the same lane's)
    if (k < last) do {
      uvec4 q = quadK(k);
      bool isOwn = (q.z & kLackingOnly) == 0u, isLacking = (q.z & uint(kOutside)) != 0u;
#ifdef FRONT_CULL
      if (ranked && q.w != 0u) {  // behind the front: placed below, by its reach
        sFrontAt[frontAt] = uint(k);
        sFrontKey[frontAt++] = (floatBitsToUint(frontReach(quadX(k), q.w)) & ~3u) | (isOwn ? 1u : 0u) | (isLacking ? 2u : 0u);
        continue;
      }
#endif
      placeQuad(k, isOwn, isLacking, at, lackingAt);
      at += isOwn ? 1 : 0;
      lackingAt += isLacking ? 1 : 0;
    } while (++k < last);
  }
  if (lane == 0) {
    sOrdered = own + frontOwn;
    sLackingOrdered = lacking + frontLacking;
  }
#ifdef FRONT_CULL
  // Those behind the front after the others, by their reach (ties in order), spread over the
  // lanes: each counts the ones before it.
  groupBarrier();
  int j = lane;
  if (ranked && j < fronts) do {
    uint key = sFrontKey[j];
    float r = uintBitsToFloat(key & ~3u);
    int ownRank = 0, lackingRank = 0, m = 0;
    do {
      uint key2 = sFrontKey[m];
      float r2 = uintBitsToFloat(key2 & ~3u);
      bool before = r2 < r || (r2 == r && m < j);
      ownRank += before && (key2 & 1u) != 0u ? 1 : 0;
      lackingRank += before && (key2 & 2u) != 0u ? 1 : 0;
    } while (++m < fronts);
    placeQuad(int(sFrontAt[j]), (key & 1u) != 0u, (key & 2u) != 0u, own + ownRank, lacking + lackingRank);
    j += LOCAL_SIZE;
  } while (j < fronts);
#endif
#ifdef QUAD_TEXELS
  memoryBarrier();  // the lists are read by all lanes
#endif
  groupBarrier();
  return ranked;
}

// Epipolar plane y in layer `layer`: its segments' samples, quads and views.
void interpolateRow(int y, int layer) {
  // Deeper layers are mostly empty: a row without a sample in this one adds nothing.
  if (uRowSkip != 0 && rowLayers[uRowBase + y] <= uint(layer)) return;
  int lane = int(gl_LocalInvocationID.x);
  int w = int(uSize.x);
  float ys = float(y) + 0.5;
  gYs = ys;
  gRow = y * w;
  float halfW = 0.5 * uSize.x * uP00;
#ifdef FRONT_CULL
  // The middle view's side (with dual, every view but those past the source's end).
  gFrontDir = halfW * (uSrcOffset - uViewOffset0 - 0.5 * float(uViews - 1) * uViewStep) < 0.0 ? 1 : -1;
#endif
  if (lane == 0) {
    sActive = 0u;
    sQuads = 0u;
    sLacking = 0u;
    sFront = 0u;
    sTrimmed = 0u;
  }

  // Segments go in the direction of the occlusion scan: with the other source to the left, the
  // samples that can hide x from it lie left of x (they move right more, being nearer).
  bool rightward = uOtherShift > 0.0;
  int segments = (w + SEGMENT - 1) / SEGMENT;
  if (lane == 0) sCrossing = -3.0e38;
  int segIndex = 0;
  do {
    gSeg0 = (rightward ? segIndex : segments - 1 - segIndex) * SEGMENT;
    int segW = min(SEGMENT, w - gSeg0);
    int blocks = (segW + EPI_COMPUTE_RUN_LIMIT - 1) / EPI_COMPUTE_RUN_LIMIT;
    if (lane == 0) sAny = 0u;
    int i = lane;
    if (i < kHiddenWords) do sHiddenBits[i] = 0u; while ((i += LOCAL_SIZE) < kHiddenWords);
    i = lane;
    if (i < kKindWords) do sKinds[i] = 0u; while ((i += LOCAL_SIZE) < kKindWords);
    groupBarrier();  // the previous segment's quads and samples are no longer read
    // The segment's samples and the three beyond it that runs and joins reach (a last, narrower
    // segment loads only as many: on llvmpipe a loop costs its longest lane's iterations). Their
    // depths first, each lane noting which of its samples (lane + m LOCAL_SIZE) are there; then
    // the rest of only those: deeper layers are mostly empty, and on llvmpipe a loop costs its
    // longest lane's iterations whatever its branches skip (atrium@3's second layers, about half
    // full, take half the iterations; a full layer the same).
    const int loaded = min(kSamples, segW + 3);
    uvec3 mine = uvec3(0u);  // bit m of word m / 32: this lane's m-th sample has a depth
    i = lane;
    int m = 0;
    if (i < loaded) do {
      int x = gSeg0 - 1 + i;
      bool inside = x >= 0 && x < w;
      float z = inside ? layerFetch(uLayerDepth, ivec2(clamp(x, 0, w - 1), y)).r : 0.0;
#ifndef OTHER_DEPTH
      sDepth[i] = z;
#endif
      if (z > 0.0) mine[m >> 5] |= 1u << uint(m & 31);
      i += LOCAL_SIZE;
      ++m;
    } while (i < loaded);
    bool any = mine != uvec3(0u);  // one store a lane, not one a sample (a shared store is a loop over lanes)
    if (mine != uvec3(0u)) do {
      int i = lane + takeLowest(mine) * LOCAL_SIZE;
      int x = gSeg0 - 1 + i;  // inside the row: only those have a depth
      ivec2 p = ivec2(x, y);
      float z = layerFetch(uLayerDepth, p).r;  // a gather again, where sDepth is a loop over lanes
      vec4 normal = layerFetch(uLayerNormal, p);
#ifdef SHARED_NORMALS
      sNormal[i] = normal;
#endif
      vec4 c = layerFetch(uLayerColor, p);
#ifdef RESOLVE
      // Texture coordinates from their coarse and fine halves (source_sample.glsl) to 16
      // bits each, as the texel stores them; the material from the coarse halves' integer
      // parts, the Lambert term beside it (as source shading shades it here); the texel
      // footprint (source_sample.glsl). The exponent's place holds the coverage code.
      float ndl = max(dot(normal.xyz, uLightDir), 0.0);
      uint material = uint(c.r) + 4u * uint(c.b);
      sColour[i] = uvec2(packUnorm2x16(fract(c.rb + c.ga * (1.0 / 256.0))),
                         material | (uint(ndl * 65535.0 + 0.5) << 16));
      vec4 f = layerFetch(uLayerSpecular, p);
      sFootprint[i] = packUnorm2x16(f.rb + f.ga * (1.0 / 255.0));
      storeRowTexel(gRow + x, uvec4(sColour[i], sFootprint[i], 0u));
#else
      storeRowTexel(gRow + x, floatBitsToUint(c));
#ifdef SPEC_PIECEWISE
      if (uSpecularOn != 0)
        prepareSpecular(i, p, sourcePosition(float(x) + 0.5, ys, z), normalize(normal.xyz), normal.w);
#endif
#endif
#ifdef OTHER_DEPTH
      // Asked here, by the lane that loaded the sample: no loop and barrier of its own.
      if (uHasOther != 0 && !heldByOther(x, y, z)) markHidden(i);
#endif
      // Its join to the next pixel (the segment's samples from the one left of it).
      int kind = 0;
      if (i <= segW && x + 1 < w) {
        ivec2 q = ivec2(x + 1, y);
        Sample r = layerSample(x + 1, layerFetch(uLayerDepth, q).r, layerFetch(uLayerNormal, q), codeTexel(q));
        kind = joinKind(layerSample(x, z, normal, c), r, ys);
      }
      atomicOr(sKinds[i >> 4], uint(1 + kind) << (2u * uint(i & 15)));
    } while (mine != uvec3(0u));
    if (any) sAny = 1u;
    memoryBarrier();  // the row texels (an image, or with LINE_WORDS its storage view) are read by all lanes
    groupBarrier();
    // Deeper layers are mostly empty: a segment without a sample adds nothing (and moves the
    // occlusion scan's carry by nothing).
    if (sAny == 0u) {
#ifdef FRONT_JOINS
      // The front's runs are read across segments: an empty one has no joins.
      int b = lane;
      if (b < blocks) do imageStore(uJoins, joinRow(y) + (gSeg0 >> 5) + b, uvec4(0u)); while ((b += LOCAL_SIZE) < blocks);
#endif
      continue;
    }
    int b = lane;
    if (b < blocks) do recordStarts(b, gSeg0 + b * EPI_COMPUTE_RUN_LIMIT, y); while ((b += LOCAL_SIZE) < blocks);
#ifdef OTHER_DEPTH
    groupBarrier();
#else
    if (uHasOther != 0) {
      // Moved into the other source's row, x lands at o(x) = xs + shift (1/z - 1/D). With the
      // other source to the left (shift > 0) a sample is hidden there when some sample left of
      // it lands right of it, less two pixels (splats reach half a pixel past their centres; one
      // pixel left cracks at pillar edges of the atrium and 1 % holes in the small-image tests,
      // though it flags a sixth of the samples where two flag nearly all); mirrored otherwise
      // (m = -o). A prefix maximum of m in scan order, in three steps: each lane's chunk, the
      // chunks' carries, the chunks again.
      int chunk = (segW + LOCAL_SIZE - 1) / LOCAL_SIZE;
      int k0 = lane * chunk, k1 = min(k0 + chunk, segW);
      float local = -3.0e38;
      int k = k0;
      if (k < k1) do local = max(local, movedColumn(rightward, k, segW)); while (++k < k1);
      sChunkMax[lane] = local;
      groupBarrier();
      if (lane == 0) {
        float running = sCrossing;
        for (int c = 0; c < LOCAL_SIZE; ++c) {
          float t = sChunkMax[c];
          sChunkMax[c] = running;
          running = max(running, t);
        }
        sCrossing = running;
      }
      groupBarrier();
      float carry = sChunkMax[lane];
      k = k0;
      if (k < k1) do {
        int i = sampleIndex(rightward ? gSeg0 + k : gSeg0 + segW - 1 - k);
        float m = movedColumn(rightward, k, segW);
        if (m > -1.0e38 && carry > m - 2.0) markHidden(i);
        carry = max(carry, m);
      } while (++k < k1);
    }
    groupBarrier();
#endif
    captureRecords(lane, blocks, segW, y);
#ifdef QUAD_TEXELS
    memoryBarrier();  // the quads (an image, or with LINE_WORDS its storage view) are read by all lanes
#endif
    groupBarrier();
    bool frontRanked = orderQuads(lane);

    const float keyScale = 65534.0 / (1.0 - uKeyLow);  // outside the loops: a division
    // Where llvmpipe's loop iterations ran out before the view loop (main), capture may have
    // stopped short and left part of the quads from an earlier row: nothing is drawn then, and
    // the workgroup is drawn again. Run out within the view loop, it draws a part of its quads'
    // spans, each texel as it would (drawing again changes nothing).
    int v = uTouchFirst + lane + int(gl_WorkGroupID.y) * LOCAL_SIZE;
    if (loopsRanOut()) v = uTouchLast + 1;
    if (v <= uTouchLast) do {
      float bv = uViewOffset0 + float(v) * uViewStep;
      float shift = halfW * (uSrcOffset - bv);
      float dist = abs(bv - uSrcOffset) * uBiasNorm;
      int line = (y * uViews + v) * w;
      bool primary = v >= uPrimaryFirst && v <= uPrimaryLast;
#ifdef SPEC_PIECEWISE
      float tv = uViews > 1 ? float(v) / float(uViews - 1) : 0.0;
#endif
#ifdef LOOP_BURN
      // Tests only: LOOP_BURN more loop iterations a view (EPIVOL_COMPUTE_LOOP_BURN), so that
      // a small frame runs out of llvmpipe's (main).
      int burnt = 0;
      for (int b = 0; b < LOOP_BURN * uTwo / 2; ++b) ++burnt;
      if (burnt < 0) atomicAdd(loopLimited, 1u);
#endif
      // The other source's own view is its first layer exactly: nothing of this one belongs there.
      if (!primary && v == uOtherView) continue;
#ifdef FRONT_CULL
      // The front test holds for the views whose rays cross to gFrontDir's side.
      bool frontSide = (shift < 0.0) == (gFrontDir > 0);
      float reach = abs(shift);
#endif
      int n = primary ? sOrdered : sLackingOrdered, i = 0;
      if (n > 0) do {
#ifdef QUAD_TEXELS
        int k = (primary ? kQuads : 2 * kQuads) + i;
#else
        int k = sOrder[(primary ? 0 : kQuads) + i];
#endif
        uvec4 qk = quadK(k);
        int pixels = int(qk.z);
        vec4 qx = quadX(k);
        float xa = qx.x + shift * qx.y;
        float xb = qx.z + shift * qx.w;
        int p0 = max(int(ceil(xa - 0.5)), 0);
        int p1 = min(int(ceil(xb - 0.5)) - 1, w - 1);
        if (p0 > p1) continue;  // empty, or turned its back to this view (xb <= xa)
        float inv = 1.0 / (xb - xa);
#ifdef FRONT_CULL
        if (qk.w != 0u && frontSide) {
          // Hidden where f0 + f1 u > 0, u = (px + 0.5 - xa) / (xb - xa) along the span.
          vec2 e = frontEnd(qk.w);
          float f0 = frontSlack(e.x, qx.x) - reach * frontGap(e.y, qx.y);
          float f1 = reach * (qx.w - qx.y) - float(gFrontDir) * (qx.z - qx.x);
          // Hidden whole (at both ends), and where they are ordered by the reach below which that
          // holds (orderQuads), so is every quad after it.
          if (f0 > 0.0 && f0 + f1 > 0.0) {
            if (frontRanked) break;
            continue;
          }
          if (f1 != 0.0) {
            float pT = clamp(xa - 0.5 + (-f0 / f1) * (xb - xa), -1.0e6, 1.0e6);
            if (f1 > 0.0)
              p1 = min(p1, int(floor(pT)) + 1);
            else
              p0 = max(p0, int(ceil(pT)) - 1);
            if (p0 > p1) continue;
          }
        }
#endif
        int pa = pixels & 0x7FFF, pb = (pixels >> 15) & 0x7FFF;
#ifdef RESOLVE
        // Joins and lone sides blend their two ends: read them once per quad (the same for
        // every invocation), not per fragment; only runs read their interior pixels.
        bool run = pb - pa > 1;
        Attributes attrA = attributesAt(sampleIndex(pa)), attrB = attributesAt(sampleIndex(pb));
#endif
        float kA = uNear * (qx.y + uInvFocus) - uintBitsToFloat(qk.x) * dist,
              kB = uNear * (qx.w + uInvFocus) - uintBitsToFloat(qk.y) * dist;
#ifdef RESOLVE
        float logStretch = log2(max((qx.z - qx.x) * inv, 1e-6));  // source pixels per view pixel
#endif
        float dk = (kB - kA) * inv;
        // The key, quantised (below), and the source column, all linear along the span, each
        // from the pixel's distance to the span's start (not stepped: a span clipped at its
        // start by FRONT_CULL draws its other pixels to the bit as it would unclipped).
        float q0 = (kA - uKeyLow) * keyScale + 0.5, dq1 = dk * keyScale;
        float dxs = (qx.z - qx.x) * inv;
        // Tested at its end (see the top of the file): every lane here has p0 <= p1, or has left.
        int px = p0;
        do {
          float t = float(px) + 0.5 - xa;
          float d = kA + t * dk, q = q0 + t * dq1, xs = qx.x + t * dxs;
          // A branch, not a continue: on llvmpipe a loop's continue mask costs more than an if's.
#ifdef WIDE_KEYS
          bool nearer = d > imageLoad(uKeys, line + px).r;
          if (nearer) imageStore(uKeys, line + px, vec4(d));
          uint dq = 1u;  // only marks the texel covered
#else
          uint dq = 1u + uint(clamp(q, 0.5, 65534.5));
          bool nearer = dq > imageLoad(uLines, line + px).x;
#endif
          if (nearer) {
            float u = (float(px) + 0.5 - xa) * inv;
#ifdef RESOLVE
            if (run) {
              int sx;
              float t = sourceBlend(xs, pa, pb, sx);
              storeAttributes(line + px, dq, attributesAtPixel(sx), attributesAtPixel(min(sx + 1, pb)), t, logStretch);
            } else {
              storeAttributes(line + px, dq, attrA, attrB, clamp(xs - 0.5 - float(pa), 0.0, 1.0), logStretch);
            }
#ifdef DEPTH_OUT
            lineDepth[line + px] = 1.0 / (mix(qx.y, qx.w, u) + uInvFocus);
#endif
#else
            // One lookup for runs, joins (pa, pa + 1) and lone sides (pa alone) alike: no branch.
            vec3 colour = colourAt(xs, pixels);
            float invZ = mix(qx.y, qx.w, u) + uInvFocus;
#if defined(SPEC_PIECEWISE)
            if (uSpecularOn != 0) {
              int sx;
              float ts = sourceBlend(xs, pa, pb, sx);
              vec3 spec = specularAt(sampleIndex(sx), tv);
              if (ts > 0.0) spec = mix(spec, specularAt(sampleIndex(min(sx + 1, pb)), tv), ts);
              colour += spec;
            }
#elif defined(SPECULAR)
            if (uSpecularOn != 0) {
              // The normal blended between the two source pixels around the fragment's source
              // column, as the colour is (and as the reference interpolates it across a
              // triangle); the material's specular colour and exponent from the nearer one.
              int sx;
              float ts = sourceBlend(xs, pa, pb, sx);
              int near = ts < 0.5 ? sx : min(sx + 1, pb);
              vec3 n = mix(sNormal[sampleIndex(sx)].xyz, sNormal[sampleIndex(min(sx + 1, pb))].xyz, ts);
              vec4 spec = vec4(layerFetch(uLayerSpecular, ivec2(near, y)).rgb, sNormal[sampleIndex(near)].w);
              vec3 pos = sourcePosition(xs, ys, 1.0 / invZ) + vec3(uSrcOffset - bv, 0.0, 0.0);
              colour += shadeSpecular(spec, normalize(n), pos);
            }
#endif
            storeTexel(line + px, uvec4(dq, halfBits(colour.r), halfBits(colour.g), halfBits(colour.b)));
#ifdef DEPTH_OUT
            lineDepth[line + px] = 1.0 / invZ;
#endif
#endif  // RESOLVE
          }
        } while (++px <= p1);
      } while (++i < n);
    } while ((v += LOCAL_SIZE * uViewChunks) <= uTouchLast);
  } while (++segIndex < segments);
  groupBarrier();
  if (lane == 0 && gl_WorkGroupID.y == 0u) {  // each chunk captures the same
    atomicAdd(rowsRun, 1u);
    atomicAdd(activePixels, sActive);
    atomicAdd(quadsBuilt, sQuads);
    atomicAdd(quadsLacking, sLacking);
    if (sFront > 0u) atomicAdd(frontQuads, sFront);
    if (sTrimmed > 0u) atomicAdd(lackingTrimmed, sTrimmed);
  }
}

#ifdef QUAD_TEXELS
uniform int uSlots;
shared int sSlot;
#endif

// A chunk of views of uRowsPerGroup rows a workgroup. llvmpipe ends every loop of a workgroup
// once all its loops have taken LP_MAX_TGSI_LOOP_ITERATIONS (65535) iterations together, whatever
// their bounds: a row past that would lose what it had left to draw. A loop of uTwo iterations at
// the end runs once then; the workgroup counts itself in loopLimited, and ComputeInterpolator
// draws the layer again with a row a workgroup, then in more chunks of views.
void main() {
  int lane = int(gl_LocalInvocationID.x);
#ifdef QUAD_TEXELS
  if (lane == 0) {
    // The first free slot from the row's own: at most uSlots / 2 are held at once.
    int s = int(gl_WorkGroupID.x) % uSlots;
    while (atomicCompSwap(slotLocks[s], 0u, 1u) != 0u) s = (s + 1) % uSlots;
    sSlot = s;
  }
  groupBarrier();
  gQuadSlot = sSlot * kSlotTexels;
#endif
  int r = int(gl_WorkGroupID.x) * uRowsPerGroup, last = min(r + uRowsPerGroup, uRows);
  do {
    int y = uRowListed != 0 ? int(rowList[r]) : r;
    // Layers uLayerIndex .. uLayerLast in turn, in each row only those that have a sample there
    // (LAYER_ARRAYS; the listed rows have uLayerIndex at least).
    int layer = uLayerIndex, end = uLayerIndex;
#ifdef LAYER_ARRAYS
    end = min(uLayerLast, int(rowLayers[uRowBase + y]) - 1);
#endif
    // A row listed for layer uLayerIndex may hold fewer layers than a later one drawn alone
    // (ComputeInterpolator's layers a dispatch each): the same for the whole workgroup.
    if (layer <= end) do {
#ifdef LAYER_ARRAYS
      gLayerSlice = uLayerSlice0 + layer;
#endif
      interpolateRow(y, layer);
      groupBarrier();  // the next row's segments reuse the shared state
    } while (++layer <= end);
  } while (++r < last);
  if (lane == 0 && loopsRanOut()) atomicAdd(loopLimited, 1u);
#ifdef QUAD_TEXELS
  memoryBarrier();
  groupBarrier();  // every lane is done with the slot
  if (lane == 0) atomicExchange(slotLocks[sSlot], 0u);
#endif
}
