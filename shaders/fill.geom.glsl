#version 430 core
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
in flat int vLayer[];
void main() {
  for (int k = 0; k < 3; ++k) {
    gl_Position = gl_in[k].gl_Position;
    gl_Layer = vLayer[0];
    EmitVertex();
  }
  EndPrimitive();
}
