#version 430 core
// Source acquisition by depth peeling (thesis 3.3.1). Layer 0 is the ordinary nearest surface;
// layer k keeps only fragments behind layer k-1 by at least the extended depth offset
// (depth_offset.glsl). Each layer stores what interpolation needs (source_sample.glsl): the
// view-independent colour, linear depth, and the normal / specular terms for per-view specular.
#include "source_sample.glsl"
#include "depth_offset.glsl"

layout(binding = 1) uniform sampler2D uPrevDepth;
uniform int uPeel;  // 0 for the first layer
#ifdef COVERAGE_EXTENT
// The previous layer's colour (resolve shading: its normal), whose alpha (w) tells thin
// samples and bands (source_sample.glsl).
layout(binding = 2) uniform sampler2D uPrevCoverage;
#endif

layout(location = 0) out vec4 oColor;   // albedo * (ambient + diffuse), alpha 1
layout(location = 1) out float oDepth;  // distance along the view axis; 0 = empty
layout(location = 2) out vec4 oNormal;  // view-space normal, w specular exponent
#ifdef LAYER_EXTRA
layout(location = 3) out vec4 oSpecular;
#endif

void main() {
  takeDerivatives();
  if (uPeel != 0) {
    float prev = texelFetch(uPrevDepth, ivec2(gl_FragCoord.xy), 0).r;
    if (prev <= 0.0) discard;  // nothing was there in front: nothing can be behind
#ifdef COVERAGE_EXTENT
    float prevAlpha = texelFetch(uPrevCoverage, ivec2(gl_FragCoord.xy), 0).a;
    if (!followsLayer(-fi.pos.z, sweptBand(), prev, prevAlpha)) discard;
#else
    if (!behindLayer(-fi.pos.z, prev)) discard;
#endif
  }
  SourceSample s = shadeSourceSample();
  oColor = s.color;
  oDepth = s.depth;
  oNormal = s.normal;
#ifdef LAYER_EXTRA
  oSpecular = s.specular;
#endif
#ifdef COVERAGE_EXTENT
  gl_FragDepth = sourceWindowDepth();  // a band's (alpha or swept) behind every triangle's
#endif
}
