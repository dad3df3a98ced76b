#version 430 core
// Multiview: routes each instanced triangle to its view's layer (gl_Layer) and moves it into
// that camera's space (offset along x, off-axis NDC shift).
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

layout(std430, binding = 0) readonly buffer Views { vec4 views[]; };  // (b, ndc shift, 0, 0)
uniform mat4 uProj;
uniform int uFirstView;

in Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } gi[];
out Vary { vec3 pos; vec3 normal; vec2 uv; flat int view; } go;

void main() {
  int v = gi[0].view;
  vec2 cam = views[v].xy;
  for (int k = 0; k < 3; ++k) {
    go.pos = gi[k].pos - vec3(cam.x, 0.0, 0.0);
    go.normal = gi[k].normal;
    go.uv = gi[k].uv;
    go.view = v;
    gl_Position = uProj * vec4(go.pos, 1.0);
    gl_Position.x += cam.y * gl_Position.w;
    gl_Layer = v - uFirstView;
    EmitVertex();
  }
  EndPrimitive();
}
