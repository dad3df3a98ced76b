#version 430 core
// 4x4 box blur of the AO term, which hides the per-pixel rotation pattern.
layout(binding = 0) uniform sampler2D uAO;
out float oAO;
void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  ivec2 size = textureSize(uAO, 0);
  float sum = 0.0;
  for (int y = -2; y < 2; ++y)
    for (int x = -2; x < 2; ++x)
      sum += texelFetch(uAO, clamp(px + ivec2(x, y), ivec2(0), size - 1), 0).r;
  oAO = sum / 16.0;
}
