#version 430 core
// Drops empty pixels and pixels inside a coalesced run; transform feedback writes the rest
// (x, y, depth, stride = pixels the run spans to the right) to a buffer sized from the layer's
// occlusion-query count.
layout(points) in;
layout(points, max_vertices = 1) out;

#include "epipolar.glsl"

in vec3 vPixel[];
out vec4 tfPixel;
void main() {
  if (vPixel[0].z <= 0.0) return;
  ivec2 p = ivec2(vPixel[0].xy);
  int e = runFrom(p.x, p.y);
  if (e < 0) return;
  tfPixel = vec4(vPixel[0], float(e - p.x));
  EmitVertex();
}
