// Shared by every scene pass: material sampling and the one lighting model, so the reference
// pipelines and the epipolar source acquisition shade identically.
//   colour = albedo * (ambient * ao + light * max(n.l, 0))  -- view independent, interpolated
//          + specular * light * pow(max(n.h, 0), exponent)  -- view dependent (thesis 3.5)

uniform sampler2D uBaseColorTex;
uniform vec4 uBaseColor;
uniform float uAlphaCutoff;  // < 0: opaque
uniform vec4 uSpecular;      // rgb colour, w exponent

uniform vec3 uLightDir;      // view space, towards the light
uniform vec3 uLightColor;
uniform float uAmbient;

#ifndef COMPUTE  // discard exists only in fragment shaders
vec4 materialAlbedo(vec2 uv) {
  vec4 c = uBaseColor * texture(uBaseColorTex, uv);
  if (uAlphaCutoff >= 0.0 && c.a < uAlphaCutoff) discard;
  return c;
}
#endif

// ndl: max(n . l, 0), the Lambert term.
vec3 shadeLambert(vec3 albedo, float ndl, float ao) {
  return albedo * (uAmbient * ao + uLightColor * ndl);
}

vec3 shadeDiffuse(vec3 albedo, vec3 n, float ao) {
  return shadeLambert(albedo, max(dot(n, uLightDir), 0.0), ao);
}

// posView: the fragment in the view space of the camera that sees it. The lobe alone (without
// colours) is what piecewise specular evaluates at its splits (interpolate.comp.glsl).
float specularLobe(float exponent, vec3 n, vec3 posView) {
  float nl = dot(n, uLightDir);
  if (nl <= 0.0 || exponent <= 0.0) return 0.0;
  vec3 v = normalize(-posView);
  vec3 h = normalize(uLightDir + v);
  return pow(max(dot(n, h), 0.0), exponent);
}

vec3 shadeSpecular(vec4 specular, vec3 n, vec3 posView) {
  return specular.rgb * uLightColor * specularLobe(specular.w, n, posView);
}
