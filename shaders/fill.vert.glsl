#version 430 core
// Fill floor F0: one full-screen triangle per layer (instance = layer), nothing else.
out flat int vLayer;
void main() {
  vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
  vLayer = gl_InstanceID;
}
