#version 430 core
// DrawDepthLayer, pass-through: the active pixel goes to the geometry shader unchanged.
layout(location = 0) in vec4 aPixel;  // x, y, depth, stride
out vec4 vPixel;
void main() { vPixel = aPixel; }
