#version 430 core
// The most trivial fragment: a constant.
layout(location = 0) out vec4 oColor;
void main() { oColor = vec4(0.5, 0.5, 0.5, 1.0); }
