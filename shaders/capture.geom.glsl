#version 430 core
// Drops empty pixels; transform feedback writes the active ones (x, y, depth, stride) to a buffer
// sized from the layer's occlusion-query count.
layout(points) in;
layout(points, max_vertices = 1) out;
in vec3 vPixel[];
out vec4 tfPixel;
void main() {
  if (vPixel[0].z > 0.0) {
    tfPixel = vec4(vPixel[0], 1.0);
    EmitVertex();
  }
}
