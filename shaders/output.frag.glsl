#version 430 core
// Slices views out of the volume straight into the output layout (a quilt, or one view when the
// grid is 1 x 1). The volume is either stored by view (layer = view, the reference pipelines) or
// by epipolar plane (layer = image row, plane row = view + first, the epipolar pipelines):
// reading the latter this way is the transpose of thesis 3.2, done on the GPU.
#ifdef VOLUME_LINES
// The compute interpolator's lines: (row * N + view) * W + x, four 16-bit words per texel: the
// depth key (0 = empty) and the colour as three halves.
layout(std430, binding = BIND_OUT_LINE_COLOR) readonly buffer LineColor { uvec2 lineColor[]; };
layout(std430, binding = BIND_OUT_LINE_DEPTH) readonly buffer LineDepth { float lineDepth[]; };
#else
layout(binding = 0) uniform sampler2DArray uColor;
layout(binding = 1) uniform sampler2DArray uDepth;
#endif
uniform int uEpipolar;     // 0: layer = view; 1: layer = row
uniform int uViewRow0;     // epipolar: plane row of view 0 (after the virtual view)
uniform ivec2 uTile;       // tile size = view size
uniform int uCols;
uniform int uViews;
uniform int uFirstView;    // view of tile 0
uniform int uDepthOn;
layout(location = 0) out vec4 oColor;
layout(location = 1) out float oDepth;

void main() {
  ivec2 q = ivec2(gl_FragCoord.xy);
  ivec2 tile = q / uTile;
  ivec2 p = q - tile * uTile;  // bottom-up within the view, as GL stores it
  int view = uFirstView + tile.y * uCols + tile.x;
  if (tile.x >= uCols || view >= uViews) {
    oColor = vec4(0.0);
    oDepth = uintBitsToFloat(0x7F800000u);
    return;
  }
#ifdef VOLUME_LINES
  int i = (p.y * uViews + view) * uTile.x + p.x;
  uvec2 c = lineColor[i];
  oColor = vec4(unpackHalf2x16(c.x).y, unpackHalf2x16(c.y), (c.x & 0xFFFFu) != 0u ? 1.0 : 0.0);
  oDepth = uDepthOn != 0 ? lineDepth[i] : uintBitsToFloat(0x7F800000u);
#else
  ivec3 t = uEpipolar != 0 ? ivec3(p.x, view + uViewRow0, p.y) : ivec3(p, view);
  oColor = texelFetch(uColor, t, 0);
  oDepth = uDepthOn != 0 ? texelFetch(uDepth, t, 0).r : uintBitsToFloat(0x7F800000u);
#endif
}
