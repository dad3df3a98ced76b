#version 430 core
// Scene geometry. Model-view matrices are camera-relative (built in double on the CPU).
// LAYERED: one instance per view; the geometry shader moves each triangle into its view.
// Otherwise uView = (camera offset b along the rail, NDC shift) for the one view being drawn.
layout(location = 0) in vec3 aPosition;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec2 aUV;

uniform mat4 uModelView;
uniform mat3 uNormalMatrix;
uniform mat4 uProj;

out Vary {
  vec3 pos;     // view space (of the rail centre when LAYERED, else of this view's camera)
  vec3 normal;
  vec2 uv;
  flat int view;
} vo;

#ifdef COVERAGE_EXTENT
// Clip z of triangles (xy) and of bands (zw): z * x + w * y (SourceLayers.h, setCoverageUniforms).
uniform vec4 uCoverageDepth;
#endif

#ifdef LAYERED
uniform int uFirstView;
#else
uniform vec2 uView;
#endif

void main() {
  vec3 p = (uModelView * vec4(aPosition, 1.0)).xyz;
  vo.normal = uNormalMatrix * aNormal;
  vo.uv = aUV;
#ifdef LAYERED
  vo.view = uFirstView + gl_InstanceID;
  vo.pos = p;
  gl_Position = vec4(0.0);
#else
  vo.view = 0;
  // Cameras share orientation, so camera i's view space is the centre's shifted along x.
  vo.pos = p - vec3(uView.x, 0.0, 0.0);
  gl_Position = uProj * vec4(vo.pos, 1.0);
  gl_Position.x += uView.y * gl_Position.w;
#ifdef COVERAGE_EXTENT
  // Coverage extent's sources: triangles where its bands cannot reach (SourceLayers.h,
  // setCoverageUniforms; coverage.geom.glsl).
  gl_Position.z = gl_Position.z * uCoverageDepth.x + gl_Position.w * uCoverageDepth.y;
#endif
#endif
}
