#version 430 core
// Coverage extent (beyond the thesis; docs/PIPELINES.md "Coverage extent"), stage 1 of 2: the
// source passes rasterize thin triangles and the edges where surfaces end on screen (open edges,
// contours) conservatively along the row.
//
// A source pixel point-samples its centre, so a strip or needle thinner than a pixel is seen by
// the sources only where a pixel centre happens to fall on it, and a sample of it says nothing of
// where within its pixel it lies; interpolated views then show it in every view or in none, where
// the reference shows it in exactly the views whose pixel centres fall on it. The same holds for
// any edge where a surface ends on screen: an open edge (a wall's, a card's side), or a contour,
// a shared edge where the surface turns away from the camera (a box's or a trunk's silhouette, a
// folded card's: the neighbour across the edge lies on the same side of it on screen). This
// shader is given, per source camera, the triangles that may be a thin object's, have an open
// edge or have a contour from that camera (ResidentScene::selectSwept, sweep_select.comp.glsl,
// which finds the contours from each triangle's adjacency; the rest skip this shader; uEdgeFlags
// says which edges). One that may be thin, is thin along x (its widest horizontal chord under
// kThinChord pixels), long along y (at least kThinLength pixels: a needle, not a speck of a dense
// mesh) and turned towards the camera (kFacing: thin in itself, not a wide facet seen edge-on) is
// drawn as it is and, beside it, the band its two side chains sweep over half a pixel outwards,
// so every pixel its chord on the row centre touches gets a fragment. Any other is drawn as it is
// and, beside each of its open edges and contours, the band that edge sweeps over half a pixel
// outwards, so a silhouette's samples say where in their pixels the surface ends. The fragment
// shader (source_sample.glsl, coverageCode) records the extent within the pixel. The bands share
// the triangle's edges exactly, so the rasterizer's own rule decides which pixel centres the
// triangle covers (the source view stays exact). The swept copies of a vertex carry its own
// attributes, so depth and shading stay inside the triangle's range (no extrapolation across a
// sliver seen edge-on), and every piece keeps the triangle's winding (gl_FrontFacing).
//
// The bands must not take a pixel from the surface whose centre it is: that would cut the
// surface's joins to its neighbours in the layer. So the bands' window depth lies behind every
// triangle's: with reversed-Z (nearer is larger, the far plane 0) it is scaled by 2^-64, which
// keeps its relative precision and leaves every triangle's own depth as it was; without, window
// depth is split into a near half for the triangles (scene.vert.glsl puts every extent source
// triangle there, swept or not) and a far one for the bands. A pixel's
// layers are then its ordinary layers first, exactly as without the sweep, and after them its
// nearest band (depth_offset.glsl, followsLayer). The interpolator resolves depth itself, so
// the order of the layers is free.
layout(triangles) in;
layout(triangle_strip, max_vertices = 15) out;

uniform vec2 uCoverageSize;   // the source layer's width and height in pixels
// Clip z of triangles (xy) and of bands (zw): z * x + w * y (SourceLayers.h, setCoverageUniforms).
uniform vec4 uCoverageDepth;

// The triangles' open edges and contours (sweep_select.comp.glsl; ResidentScene::draw): bit k
// for the edge from corner k to corner k + 1, bit 3 when it may be a thin object's
// (thinCapable), and bit 4 + k when that edge is a crease, a word per triangle of the draw.
layout(binding = BIND_EDGE_FLAGS) uniform usamplerBuffer uEdgeFlags;
uniform int uEdgeFlagBase;

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } gi[];
out Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } go;
// The triangle in window coordinates, p q its diagonal (below) and r the third vertex; coverR.z is
// kind + 4 * open + 32 * crease: kind 0 for a triangle that is not thin, 1 for a thin one, 2 for a thin one's
// bands, 3 for the bands along a wide one's open edges; open the open edges and crease the
// creases, bit 0 for p q, 1 for q r, 2 for r p.
flat out vec4 coverPQ;
flat out vec3 coverR;
// The triangle's window depth (as drawn, before a band's mapping) at p, q and r: it is affine on
// screen, so a band is ordered by its surface's depth where its extent lies
// (source_sample.glsl, bandWindowDepth) rather than its edge's.
flat out vec3 coverWindowZ;
uniform vec2 uWindowZ;  // window depth = NDC z * x + y
// A thin triangle's strip lines (ThinGeometry.h, thinStrips; bits 7-27 of its flags: 1 + the
// index, two texels each): the two edges of its strip beside it, in its plane coordinates. Out
// as window positions of their ends, (x0, y0, x1, y1) each; both zero where it has none.
layout(binding = BIND_EDGE_STRIPS) uniform samplerBuffer uEdgeStrips;
flat out vec4 coverStripA, coverStripB;

const float kThinChord = 1.0;
const float kThinLength = 2.0;
const float kFacing = 0.3;  // cosine to the line of sight: within about 73 degrees of facing
// An edge that rises at all can cross a row centre, however flat it is (a card's fold seen
// from above: a third of a pixel over eight); only a level one gets no band.
const float kOpenRise = 1e-4;

vec2 gWindow[3];
vec4 gCoverPQ = vec4(0.0);  // what coverPQ and coverR say, written before every vertex (outputs are
vec3 gCoverR = vec3(0.0);   // undefined after EmitVertex)
vec3 gCoverWindowZ = vec3(0.0);
vec4 gStripA = vec4(0.0), gStripB = vec4(0.0);

vec2 windowOf(vec4 c) { return (c.xy / c.w * 0.5 + 0.5) * uCoverageSize; }

void emitVertex(int k, float dx, bool band) {
  go.pos = gi[k].pos;
  go.normal = gi[k].normal;
  go.uv = gi[k].uv;
  go.view = gi[k].view;
  coverPQ = gCoverPQ;
  coverR = gCoverR;
  coverWindowZ = gCoverWindowZ;
  coverStripA = gStripA;
  coverStripB = gStripB;
  vec4 c = gl_in[k].gl_Position;
  c.x += dx * 2.0 / uCoverageSize.x * c.w;  // dx pixels along the row
  // The vertex shader has put the triangle's depth where bands cannot reach (uCoverageDepth.xy);
  // a band's is the original depth mapped by uCoverageDepth.zw.
  if (band) c.z = (c.z - c.w * uCoverageDepth.y) / uCoverageDepth.x * uCoverageDepth.z + c.w * uCoverageDepth.w;
  gl_Position = c;
  EmitVertex();
}

// One band as a strip over `n` chain vertices (rising in y), each beside its copy moved by dx.
// Unswapped, every triangle of it turns with the sign of dx (its first may be degenerate, where
// the chain starts along a flat edge; a strip keeps the winding throughout); the pairs are
// swapped where that differs from the triangle's own (area2's sign).
void emitBand(int chain[3], int n, float dx, float area2) {
  bool swap = (dx > 0.0) != (area2 > 0.0);
  for (int k = 0; k < n; ++k) {
    emitVertex(chain[k], swap ? dx : 0.0, true);
    emitVertex(chain[k], swap ? 0.0 : dx, true);
  }
  EndPrimitive();
}

// The clip position of the point with plane coordinates ab (v0 + a (v1 - v0) + b (v2 - v0)):
// clip positions are affine in the point.
vec4 planeClip(vec2 ab) {
  return gl_in[0].gl_Position + ab.x * (gl_in[1].gl_Position - gl_in[0].gl_Position) +
         ab.y * (gl_in[2].gl_Position - gl_in[0].gl_Position);
}

// A strip line's ends in window coordinates; false when one lies behind the camera.
bool stripLine(vec4 planar, out vec4 window) {
  vec4 a = planeClip(planar.xy), b = planeClip(planar.zw);
  window = vec4(windowOf(a), windowOf(b));
  return a.w > 1e-6 && b.w > 1e-6;
}

void main() {
  bool inFront = true;
  for (int k = 0; k < 3; ++k) {
    inFront = inFront && gl_in[k].gl_Position.w > 1e-6;
    gWindow[k] = inFront ? windowOf(gl_in[k].gl_Position) : vec2(0.0);
  }
  vec2 w[3] = gWindow;
  float area2 = (w[1].x - w[0].x) * (w[2].y - w[0].y) - (w[2].x - w[0].x) * (w[1].y - w[0].y);
  float yLow = min(w[0].y, min(w[1].y, w[2].y)), yHigh = max(w[0].y, max(w[1].y, w[2].y));
  float height = yHigh - yLow;
  // The widest horizontal chord of a triangle is twice its area over its height. A triangle
  // seen nearly edge-on is thin on screen only: a facet of a wider surface (a column's side, an
  // arch's soffit), whose neighbours cover what it does not.
  vec3 n = cross(gi[1].pos - gi[0].pos, gi[2].pos - gi[0].pos);
  vec3 toward = gi[0].pos + gi[1].pos + gi[2].pos;
  bool facing = abs(dot(n, toward)) >= kFacing * length(n) * length(toward);
  uint flags = inFront ? texelFetch(uEdgeFlags, uEdgeFlagBase + gl_PrimitiveIDIn).r : 0u;
  // Only a triangle that may be a thin object's: a wide surface's facet along its open edge is
  // narrow on screen too, but its neighbours cover what it does not.
  bool thin = (flags & 8u) != 0u && facing && height >= kThinLength && abs(area2) < kThinChord * height;
  uint strip = flags >> 7;
  if (thin && strip != 0u) {
    vec4 a, b;
    bool front = stripLine(texelFetch(uEdgeStrips, int(2u * (strip - 1u))), a);
    front = stripLine(texelFetch(uEdgeStrips, int(2u * (strip - 1u) + 1u)), b) && front;
    if (front) {
      gStripA = a;
      gStripB = b;
    }
  }

  // Its diagonal: a strip or a slat is two such triangles sharing it, and the fragment shader
  // completes each to the parallelogram across it. That is the longest edge that goes on into
  // the same surface (neither open, a contour nor a crease), else the longest: by length alone,
  // a slat's narrow face cut into cells under a pixel wide has sides about as long as the
  // diagonal, and a side taken for it left a triangle's extent at the diagonal.
  uint ends = (flags | (flags >> 4)) & 7u;  // open edges, contours and creases
  int e = 0;
  float longest = -1.0;
  for (int pass = 0; pass < 2 && longest < 0.0; ++pass)
    for (int k = 0; k < 3; ++k) {
      vec2 d = w[(k + 1) % 3] - w[k];
      if ((pass == 0 && (ends & (1u << uint(k))) != 0u) || dot(d, d) <= longest) continue;
      longest = dot(d, d);
      e = k;
    }
  // A wide triangle's open edges and contours (where its surface ends): the fragment shader
  // bounds each sample's extent by them, and a band half a pixel outwards along each one that
  // rises gives the pixels beside it whose centres it misses a sample of how far into them the
  // surface reaches. A thin triangle is completed across its diagonal instead.
  // Its creases (where two faces of a solid meet: a slat's or a box's edges) bound a wide one's
  // extents too, without bands: the face beyond has its own samples (coverageCode).
  uint open = flags & 7u, crease = (flags >> 4) & 7u;
  uint openPQR = ((open >> e) | (open << (3 - e))) & 7u;
  uint creasePQR = ((crease >> e) | (crease << (3 - e))) & 7u;
  uint edgesPQR = 4u * openPQR + 32u * creasePQR;
  for (int k = 0; k < 3; ++k) {
    vec4 c = gl_in[(e + k) % 3].gl_Position;
    gCoverWindowZ[k] = inFront ? c.z / c.w * uWindowZ.x + uWindowZ.y : 0.0;
  }
  gCoverPQ = vec4(w[e], w[(e + 1) % 3]);
  gCoverR = vec3(w[(e + 2) % 3], float((thin ? 1u : 0u) + edgesPQR));
  for (int k = 0; k < 3; ++k) emitVertex(k, 0.0, false);
  EndPrimitive();
  if (!thin) {
    gCoverR.z = float(3u + edgesPQR);
    for (int k = 0; k < 3; ++k) {
      vec2 a = w[k], b = w[(k + 1) % 3], r = w[(k + 2) % 3];
      if ((open & (1u << k)) == 0u || abs(b.y - a.y) < kOpenRise) continue;
      // Outwards: away from the third corner, along the row.
      float xLine = mix(a.x, b.x, (r.y - a.y) / (b.y - a.y));
      int chain[3] = a.y < b.y ? int[3](k, (k + 1) % 3, 0) : int[3]((k + 1) % 3, k, 0);
      emitBand(chain, 2, r.x > xLine ? -0.5 : 0.5, area2);
    }
    return;
  }

  // The bands: with a (lowest), b, c (highest) by window y, the left chain runs a b c when b lies
  // left of the edge a c, else a c; the right chain is the other one.
  int a = 0, b = 1, c = 2;
  if (w[b].y < w[a].y) { int t = a; a = b; b = t; }
  if (w[c].y < w[b].y) { int t = b; b = c; c = t; }
  if (w[b].y < w[a].y) { int t = a; a = b; b = t; }
  float side = (w[c].x - w[a].x) * (w[b].y - w[a].y) - (w[c].y - w[a].y) * (w[b].x - w[a].x);
  bool bLeft = side > 0.0;
  gCoverR.z = float(2u + edgesPQR);
  int three[3] = int[3](a, b, c), two[3] = int[3](a, c, c);
  emitBand(bLeft ? three : two, bLeft ? 3 : 2, -0.5, area2);
  emitBand(bLeft ? two : three, bLeft ? 2 : 3, 0.5, area2);
}
