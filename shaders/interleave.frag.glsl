#version 430 core
// The panel's native image of a lenticular display, straight from the view volume: each
// sub-pixel shows the view its lenticule sends towards the viewer there (the public Looking
// Glass interleave, docs/DISPLAYS.md). The phase is in 32-bit fixed point (2^32 = one period,
// wrapping = fract), computed by epivol::interleavePhase on the CPU, so this pass and a CPU
// implementation pick the same view for every sub-pixel; texels are fetched, never filtered.
#include "volume_read.glsl"
uniform uvec3 uPhase;    // per sub-pixel, per panel row, at sub-pixel 0 of row 0
uniform ivec2 uPanel;    // screenW, screenH
uniform ivec2 uOrigin;   // panel pixel of this target's (0, 0): strips of a large panel
uniform int uInvView;
uniform int uMirror;     // flipImageX: the image is mirrored on the panel
layout(location = 0) out vec4 oColor;
layout(location = 1) out float oDepth;

void main() {
  ivec2 q = ivec2(gl_FragCoord.xy) + uOrigin;  // panel pixel, rows from the bottom
  // Nearest view texel to the panel pixel's centre, the view stretched over the panel.
  ivec2 t = ((2 * q + 1) * uTile) / (2 * uPanel);
  if (uMirror != 0) t.x = uTile.x - 1 - t.x;
  vec3 rgb;
  for (int i = 0; i < 3; ++i) {
    uint phase = uint(3 * q.x + i) * uPhase.x + uint(q.y) * uPhase.y + uPhase.z;
    uint hi, lo;
    umulExtended(phase, uint(uViews), hi, lo);  // hi = floor(phase * views / 2^32)
    int view = uInvView != 0 ? uViews - 1 - int(hi) : int(hi);
    vec4 c;
    float d;
    readVolume(view, t, c, d);
    rgb[i] = c[i];
  }
  oColor = vec4(rgb, 1.0);
  oDepth = kNoDepth;
}
