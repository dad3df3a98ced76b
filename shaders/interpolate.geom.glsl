#version 430 core
// DrawDepthLayer (thesis 3.3.2): each active source pixel becomes quads in its row's epipolar
// plane (gl_Layer = row). Plane x is the image column, plane y the view: row 0 and row N + 1
// are the two virtual views, so vendor edge rules never drop view 0 or view N - 1.
//
// A surface point seen at source column xs (pixels) and depth z lands in the view with camera
// offset b at  xs + (W/2) P00 (b_s - b) (1/z - 1/D)  (1/D = 0 for a parallel rail): straight
// lines in the plane, for parallel and off-axis rails alike.
//
// Quads: where the right neighbour continues the same surface, one quad joins the two pixel
// centres (so slanted surfaces stretch without cracks and colour interpolates between them);
// where a side has no continuation, a half-pixel quad slightly wider than half a pixel covers
// it. Each quad is split at the source's row: there the depth bias (proportional to the
// distance from the source camera, so the nearer source wins where sources overlap) has its kink.
layout(points) in;
layout(triangle_strip, max_vertices = 12) out;

layout(binding = 0) uniform sampler2D uLayerColor;
layout(binding = 1) uniform sampler2D uLayerDepth;
layout(binding = 2) uniform sampler2D uLayerNormal;
#ifdef SPECULAR
layout(binding = 3) uniform sampler2D uLayerSpecular;
#endif

uniform vec2 uSize;         // W, H of a view
uniform float uP00, uP11;
uniform float uInvFocus;    // 1 / D, or 0
uniform float uSrcOffset;   // b_s
uniform float uSrcShift;    // NDC shift of the source camera
uniform float uSrcRow;      // the source camera's position in view units (may be fractional)
uniform float uViewOffset0; // b of view 0
uniform float uViewStep;    // b(view + 1) - b(view)
uniform int uViews;         // N
uniform float uBias;        // relative depth bias per unit of normalised distance
uniform float uBiasNorm;    // 1 / (largest |b - b_s| over the rail)
uniform float uBiasSide;    // 0: source inside the rail (|b - b_s|); +-1: at an end, see quad()
uniform float uDepthScale;  // 1 / (far * margin): linear depth to [0, 1]
uniform int uZeroToOne;     // clip z range
uniform float uWiden;       // how much wider than half a pixel a lone side is
uniform float uEdgeBias;    // extra relative bias of lone sides (silhouettes), see emit()

in vec4 vPixel[];
out Epi {
  noperspective vec4 color;
  noperspective vec3 posSrc;  // source-camera view space
  noperspective vec3 normal;
  noperspective float depth;
  flat vec4 specular;
} eo;

struct Sample {
  float xs;     // source column (continuous, pixels)
  float z;      // depth
  vec4 color;
  vec3 normal;
};

vec4 gSpecular = vec4(0.0);  // this pixel's specular colour and exponent; outputs are reset by EmitVertex
float gSlope = 0.0;  // depth change to the continuous neighbours, for the slope-scaled bias

vec3 sourcePosition(float xs, float ys, float z) {
  float ndcX = xs / uSize.x * 2.0 - 1.0, ndcY = ys / uSize.y * 2.0 - 1.0;
  return vec3((ndcX - uSrcShift) * z / uP00, ndcY * z / uP11, -z);
}

void emit(Sample s, float ys, float t, int layer, float edge) {
  float b = uViewOffset0 + t * uViewStep;
  float x = s.xs + 0.5 * uSize.x * uP00 * (uSrcOffset - b) * (1.0 / s.z - uInvFocus);
  float rowY = t + 1.5;  // plane row centre of view t (row 0 is the first virtual view)
  // Depth bias growing with the distance from the source camera, so that where sources overlap
  // the nearer one wins (thesis 3.3.2). Its size is relative (uBias z) plus this pixel's depth
  // slope: a flat half-pixel quad, or z interpolated linearly in screen space, can otherwise be
  // nearer than the surface it approximates by up to one pixel's slope, and would then beat the
  // other source's exact sample of that surface, even at that source's own view.
  // A lone side (a silhouette) splats up to half a pixel beyond the true edge; where another
  // source's sample of what lies behind is there, that sample should win near that source. The
  // extra edge bias gives it that precedence while a real occluder (farther in front than the
  // bias) still wins.
  float dist = uBiasSide == 0.0 ? abs(b - uSrcOffset) : uBiasSide * (b - uSrcOffset);
  float bias = ((uBias + edge * uEdgeBias) * s.z + gSlope) * dist * uBiasNorm;
  float d = (s.z + clamp(bias, -0.5 * s.z, s.z)) * uDepthScale;
  gl_Position = vec4(x / uSize.x * 2.0 - 1.0, rowY / float(uViews + 2) * 2.0 - 1.0,
                     uZeroToOne != 0 ? d : d * 2.0 - 1.0, 1.0);
  gl_Layer = layer;
  eo.color = s.color;
  eo.posSrc = sourcePosition(s.xs, ys, s.z);
  eo.normal = s.normal;
  eo.depth = s.z;
  eo.specular = gSpecular;
  EmitVertex();
}

// One quad between samples a (left) and b (right), spanning every view plus the virtual ones.
// A source inside the rail (center) needs a split at its own row, where |b - b_s| has its kink;
// a source at an end (dual) sees every real view on one side, so the signed distance is linear
// over the whole quad (only the virtual view beyond the source gets a negative bias, and it is
// never read) and one segment, two triangles, suffices.
void quad(Sample a, Sample b, float ys, int layer, float edge) {
  float ts[3] = float[3](-1.0, clamp(uSrcRow, -1.0, float(uViews)), float(uViews));
  for (int k = 0; k < 3; ++k) {
    if (k == 1 && uBiasSide != 0.0) continue;
    emit(a, ys, ts[k], layer, edge);
    emit(b, ys, ts[k], layer, edge);
  }
  EndPrimitive();
}

Sample fetch(ivec2 p) {
  Sample s;
  s.xs = float(p.x) + 0.5;
  s.z = texelFetch(uLayerDepth, p, 0).r;
  s.color = texelFetch(uLayerColor, p, 0);
  s.normal = texelFetch(uLayerNormal, p, 0).xyz;
  return s;
}

// Whether pixels l and r (r = l + 1) are joined: 1 when their normals face the same way and
// either one's tangent plane predicts the other's depth within 2 % (one surface; the normal
// check keeps a silhouette's grazing tangent plane from "predicting" the wall behind it); 2 when only their disparities differ by under a pixel
// over the whole rail (joining cannot tear anything visible, but they may be two thin objects
// with a gap between them, so the join is treated like a silhouette for the bias); 0 otherwise.
// Symmetric, so both pixels agree.
int joinKind(Sample l, Sample r, float ys) {
  if (l.z <= 0.0 || r.z <= 0.0) return 0;
  vec3 pl = sourcePosition(l.xs, ys, l.z), pr = sourcePosition(r.xs, ys, r.z);
  vec3 dl = pl / l.z, dr = pr / r.z;  // rays with unit depth
  float nl = dot(l.normal, dr), nr = dot(r.normal, dl);
  bool okL = abs(nl) > 1e-4 && abs(dot(l.normal, pl) / nl - r.z) < 0.02 * r.z;
  bool okR = abs(nr) > 1e-4 && abs(dot(r.normal, pr) / nr - l.z) < 0.02 * l.z;
  if ((okL || okR) && dot(l.normal, r.normal) > 0.0) return 1;
  float span = abs(uViewStep) * float(uViews + 1);
  return 0.5 * uSize.x * uP00 * span * abs(1.0 / l.z - 1.0 / r.z) < 1.0 ? 2 : 0;
}

void main() {
  ivec2 p = ivec2(vPixel[0].xy);
  float ys = float(p.y) + 0.5;
  Sample c = fetch(p);
#ifdef SPECULAR
  gSpecular = vec4(texelFetch(uLayerSpecular, p, 0).rgb, texelFetch(uLayerNormal, p, 0).w);
#else
  gSpecular = vec4(0.0);
#endif
  int w = int(uSize.x);
  Sample l = p.x > 0 ? fetch(p - ivec2(1, 0)) : c;
  Sample r = p.x + 1 < w ? fetch(p + ivec2(1, 0)) : c;
  int left = p.x > 0 ? joinKind(l, c, ys) : 0;
  int right = p.x + 1 < w ? joinKind(c, r, ys) : 0;
  bool joinLeft = left != 0, joinRight = right != 0;
  gSlope = max(joinLeft ? abs(c.z - l.z) : 0.0, joinRight ? abs(r.z - c.z) : 0.0);
  Sample edge = c;
  if (!joinLeft) {
    edge.xs = c.xs - 0.5 - uWiden;
    quad(edge, c, ys, p.y, 1.0);
  }
  if (joinRight) {
    quad(c, r, ys, p.y, right == 2 ? 1.0 : 0.0);
  } else {
    edge.xs = c.xs + 0.5 + uWiden;
    quad(c, edge, ys, p.y, 1.0);
  }
}
