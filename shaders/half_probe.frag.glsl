#version 430 core
// Writes known values into an RGBA16F target so the host can see how this driver's framebuffer
// converts float to half (round to nearest even, or toward zero): single-pass acquisition packs
// its node colours the same way, so its layers equal depth peeling's bit for bit.
uniform vec4 uProbe[4];
layout(location = 0) out vec4 oColor;
void main() { oColor = uProbe[clamp(int(gl_FragCoord.x), 0, 3)]; }
