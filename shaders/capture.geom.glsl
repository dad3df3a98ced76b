#version 430 core
// Scans one block of a source row and writes, by transform feedback, one record per pixel that
// starts a run or stands alone: (x, y, depth, stride = pixels its run spans to the right).
// Empty pixels and pixels inside a run are dropped. Scanning whole blocks visits each pixel once
// (a pixel-parallel capture would replay its block for every pixel). The buffer is sized from
// the layer's occlusion-query count, which bounds its active pixels.
layout(points) in;
layout(points, max_vertices = 64) out;

#include "epipolar.glsl"

in int vBlock[];
out vec4 tfPixel;

void main() {
  int w = int(uSize.x);
  int blocksPerRow = (w + uRunLimit - 1) / uRunLimit;
  int y = vBlock[0] / blocksPerRow;
  int x0 = (vBlock[0] % blocksPerRow) * uRunLimit;
  int x1 = min(x0 + uRunLimit, w);
  int i = x0;
  while (i < x1) {
    float z = texelFetch(uLayerDepth, ivec2(i, y), 0).r;
    if (z <= 0.0) {
      ++i;
      continue;
    }
    int e = runEnd(i, y);
    tfPixel = vec4(float(i), float(y), z, float(e - i));
    EmitVertex();
    EndPrimitive();
    i = e > i ? e : i + 1;
  }
}
