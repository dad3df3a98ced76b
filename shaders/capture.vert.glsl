#version 430 core
// CaptureActivePixels (thesis 3.3.2): one vertex per source pixel, from gl_VertexID alone.
layout(binding = 1) uniform sampler2D uLayerDepth;
uniform int uWidth;
out vec3 vPixel;  // x, y, depth
void main() {
  ivec2 p = ivec2(gl_VertexID % uWidth, gl_VertexID / uWidth);
  vPixel = vec3(p, texelFetch(uLayerDepth, p, 0).r);
}
