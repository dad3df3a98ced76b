#version 430 core
// Slices views out of the volume straight into the output layout (a quilt, or one view when the
// grid is 1 x 1). Reading a volume stored by epipolar plane this way is the transpose of thesis
// 3.2, done on the GPU; with REFOCUS the volume is sheared as it is read (volume_read.glsl).
#include "volume_read.glsl"
uniform int uCols;
uniform int uFirstView;    // view of tile 0
layout(location = 0) out vec4 oColor;
layout(location = 1) out float oDepth;

void main() {
  ivec2 q = ivec2(gl_FragCoord.xy);
  ivec2 tile = q / uTile;
  ivec2 p = q - tile * uTile;  // bottom-up within the view, as GL stores it
  int view = uFirstView + tile.y * uCols + tile.x;
  if (tile.x >= uCols || view >= uViews) {
    oColor = vec4(0.0);
    oDepth = kNoDepth;
    return;
  }
  readVolume(view, p, oColor, oDepth);
}
