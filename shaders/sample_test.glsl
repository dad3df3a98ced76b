// Whether a triangle may cover a pixel centre of a view: the test of sample culling
// (sample_cull.comp.glsl) and of coverage extent's selection for the triangles it does not sweep
// (sweep_select.comp.glsl). Window coordinates come from rows the host composes in double: the
// draw's model-view, the camera's offset, the projection, its NDC shift (scene.vert.glsl) and the
// viewport. A triangle is dropped only where the rasterizer would draw nothing of it.

// Bounds are widened by more than the rasterizer's snapping to 1/256 pixel and the float rounding
// of this transform and the vertex shader's: CULL_EPS pixels, 1e-5 of the window coordinates
// and the view, and the rounding of the sums they come from, whose terms may be much larger
// (vertices far from their model's origin, brought near the camera): the host bounds those per
// draw from the primitive's bounds, as `terms` (x * w, y * w and w: sample_cull.comp.glsl).
const float CULL_EPS = 1.0 / 64.0;

// Whether [lo, hi] holds a pixel centre i + 0.5 of a view of `size` pixels, widened by `eps` as
// above, for window coordinates from sums of rounding `termX` and `termW` (in x * w and w) at
// least `minW` deep. Not finite: yes.
bool holdsCentre(float lo, float hi, float size, float termX, float termW, float minW, out float eps) {
  float m = max(abs(lo), abs(hi));
  eps = CULL_EPS + 1e-5 * (m + size) + (termX + m * termW) / minW;
  if (isnan(lo) || isinf(lo) || isnan(hi) || isinf(hi) || isnan(eps) || isinf(eps)) return true;
  return max(ceil(lo - eps - 0.5), 0.0) <= min(floor(hi + eps - 0.5), size - 1.0);
}

// Whether some corner is at or behind the eye plane, or not finite: the clipper decides.
bool leftToClipper(vec3 w) { return any(isnan(w)) || any(isinf(w)) || !all(greaterThan(w, vec3(0.0))); }

// Whether the triangle of window corners (x[k], y[k]) faces away (clockwise: GL_CULL_FACE with
// counter-clockwise front faces) by more than corners moved by `eps` could turn.
bool facesAway(vec3 x, vec3 y, float eps) {
  vec2 e1 = vec2(x.y - x.x, y.y - y.x), e2 = vec2(x.z - x.x, y.z - y.x), e3 = e2 - e1;
  float area2 = e1.x * e2.y - e1.y * e2.x;  // > 0: counter-clockwise, front-facing
  return area2 < -4.0 * eps * (length(e1) + length(e2) + length(e3) + 4.0 * eps);
}

// Corners a0..a2 (object space, w = 1) seen through rows (x * w, y * w, w) of a view of `size`
// with the rounding bounds `terms` (x, y, w): whether the triangle may cover one of its pixel
// centres (single-sided: and face it).
bool mayCoverSampleOf(vec4 a0, vec4 a1, vec4 a2, vec4 rowX, vec4 rowY, vec4 rowW, vec3 terms, vec2 size,
                      bool singleSided) {
  vec3 w = vec3(dot(rowW, a0), dot(rowW, a1), dot(rowW, a2));
  if (leftToClipper(w)) return true;
  float minW = min(w.x, min(w.y, w.z));
  vec3 y = vec3(dot(rowY, a0), dot(rowY, a1), dot(rowY, a2)) / w;
  vec3 x = vec3(dot(rowX, a0), dot(rowX, a1), dot(rowX, a2)) / w;
  float epsX, epsY;
  if (!holdsCentre(min(y.x, min(y.y, y.z)), max(y.x, max(y.y, y.z)), size.y, terms.y, terms.z, minW, epsY)) return false;
  if (!holdsCentre(min(x.x, min(x.y, x.z)), max(x.x, max(x.y, x.z)), size.x, terms.x, terms.z, minW, epsX)) return false;
  return !singleSided || !facesAway(x, y, max(epsX, epsY));
}
