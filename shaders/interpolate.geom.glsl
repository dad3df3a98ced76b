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

#include "epipolar.glsl"

#ifdef SPECULAR
layout(binding = BIND_LAYER_SPECULAR) uniform sampler2D uLayerSpecular;
#endif

uniform float uInvFocus;    // 1 / D, or 0
uniform float uSrcOffset;   // b_s
uniform float uSrcRow;      // the source camera's position in view units (may be fractional)
uniform float uViewOffset0; // b of view 0
uniform float uBias;        // relative depth bias per unit of normalised distance
uniform float uBiasNorm;    // 1 / (largest |b - b_s| over the rail)
uniform float uNear;        // near plane: the depth written is near / z (see emit())
uniform int uZeroToOne;     // clip z range
uniform float uWiden;       // how much wider than half a pixel a lone side is
uniform float uEdgeBias;    // extra relative bias of lone sides (silhouettes), see emit()

in vec4 vPixel[];
out Epi {
  noperspective vec4 color;
  noperspective vec3 posSrc;  // source-camera view space
  noperspective vec3 normal;
  noperspective float invDepth;  // 1 / z, linear in the plane for planar runs
  noperspective float xs;     // source column, for runs
  flat vec4 specular;
  flat ivec2 run;             // (source row, 1 when the fragment shader fetches the colour)
} eo;

int gRun = 0;  // set while a coalesced run's quad is emitted


vec4 gSpecular = vec4(0.0);  // this pixel's specular colour and exponent; outputs are reset by EmitVertex
float gSlope = 0.0;  // depth change to the continuous neighbours, for the slope-scaled bias


// Where sample s lands in the plane at view t (fractional; -1 and N are the virtual views).
float planeX(Sample s, float t) {
  float b = uViewOffset0 + t * uViewStep;
  return s.xs + 0.5 * uSize.x * uP00 * (uSrcOffset - b) * (1.0 / s.z - uInvFocus);
}

void emit(Sample s, float ys, float t, int layer, float edge) {
  float b = uViewOffset0 + t * uViewStep;
  float x = planeX(s, t);
  float rowY = t + float(EPI_VIRTUAL_VIEWS) + 0.5;  // plane row centre of view t (after the virtual view)
  // Depth bias growing with the distance from the source camera, so that where sources overlap
  // the nearer one wins (thesis 3.3.2). Its size is relative (uBias z) plus this pixel's depth
  // slope: a flat half-pixel quad, or z interpolated linearly in screen space, can otherwise be
  // nearer than the surface it approximates by up to one pixel's slope, and would then beat the
  // other source's exact sample of that surface, even at that source's own view.
  // A lone side (a silhouette) splats up to half a pixel beyond the true edge; where another
  // source's sample of what lies behind is there, that sample should win near that source. The
  // extra edge bias gives it that precedence while a real occluder (farther in front than the
  // bias) still wins.
  float dist = abs(b - uSrcOffset);
  float bias = ((uBias + edge * uEdgeBias) * s.z + gSlope) * dist * uBiasNorm;
  // Depth is written as near / z and tested with GL_GREATER: 1/z is what varies linearly across
  // a planar run (z itself does not, and a slanted run's interior would sink behind the surface
  // it is), and like reversed-Z it keeps float precision at every distance.
  float d = uNear / (s.z + clamp(bias, -0.5 * s.z, s.z));
  gl_Position = vec4(x / uSize.x * 2.0 - 1.0, rowY / float(uViews + 2 * EPI_VIRTUAL_VIEWS) * 2.0 - 1.0,
                     uZeroToOne != 0 ? d : d * 2.0 - 1.0, 1.0);
  gl_Layer = layer;
  eo.color = s.color;
  eo.posSrc = sourcePosition(s.xs, ys, s.z);
  eo.normal = s.normal;
  eo.invDepth = 1.0 / s.z;
  eo.specular = gSpecular;
  eo.xs = s.xs;
  eo.run = ivec2(layer, gRun);
  EmitVertex();
}

// One quad between samples a (left) and b (right), spanning the views where a stays left of b.
// Its edges are straight lines in the plane; where they cross, the surface between a and b
// turns its back to the cameras beyond (a wall seen ever more edge-on), so the quad is clipped
// at the crossing rather than drawn as a bow-tie, which would also leave part of the views before
// the crossing uncovered. The source's own row always lies inside (there b is right of a).
// Each quad is split at the source's own row: there the bias has its kink, and with depth
// written as near / (z + bias) (not linear in the bias) a vertex at that row is what keeps the
// source's own view exact (without the split, dual's end views fell from 58 to 34 dB).
void quad(Sample a, Sample b, float ys, int layer, float edge) {
  float t0 = -1.0, t1 = float(uViews);
  float w0 = planeX(b, t0) - planeX(a, t0), w1 = planeX(b, t1) - planeX(a, t1);
  float tc = t0 + (t1 - t0) * w0 / (w0 - w1);  // where the width is zero, if it changes sign
  if (w0 <= 0.0 && w1 > 0.0) t0 = tc;
  if (w0 > 0.0 && w1 <= 0.0) t1 = tc;
  if (w0 <= 0.0 && w1 <= 0.0) return;
  float ts[3] = float[3](t0, clamp(uSrcRow, t0, t1), t1);
  for (int k = 0; k < 3; ++k) {
    emit(a, ys, ts[k], layer, edge);
    emit(b, ys, ts[k], layer, edge);
  }
  EndPrimitive();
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
  int stride = int(vPixel[0].w);
  if (stride > 0) {
    gRun = 1;
    quad(c, fetch(p + ivec2(stride, 0)), ys, p.y, 0.0);
    gRun = 0;
  } else if (joinRight) {
    quad(c, r, ys, p.y, right == 2 ? 1.0 : 0.0);
  } else {
    edge.xs = c.xs + 0.5 + uWiden;
    quad(c, edge, ys, p.y, 1.0);
  }
}
