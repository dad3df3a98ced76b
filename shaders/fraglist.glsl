// The node layout of the single-pass fragment lists, shared by fraglist.frag.glsl and
// fraglist_resolve.comp.glsl (the host's SinglePassAcquisition::nodeBytes matches it): two
// uvec4 a node (node i at 2i and 2i + 1), written a uvec4 at a time (on llvmpipe each
// storage-buffer access is a loop over the SIMD lanes, whatever its width; an image store was
// slower still) and read by the resolve as an RGBA32UI image (one gather a load):
//   head   next   index of the next node of the pixel, NODE_END at the end of the list
//          depth  linear view depth (float bits), what the layer stores and the depth offset tests
//          wz     window depth gl_FragCoord.z (float bits), the order peeling's depth test resolves
//          rg     colour red and green, packHalf2x16
//   body   ba     colour blue and alpha; normal xy and zw (zw: z and the exponent) likewise;
//          specular packUnorm4x8 (LAYER_EXTRA; 0 otherwise)
const uint NODE_END = 0xffffffffu;

// Colour and normal go into RGBA16F layers. Peeling's layers get them through the framebuffer's
// float-to-half conversion, which rounds toward zero on some drivers (llvmpipe) and to nearest
// on others; packHalf2x16 rounds to nearest. With HALF_TOWARD_ZERO (the host probes the
// framebuffer once, SinglePassAcquisition::probeHalfRounding) values are first truncated to
// the half grid, so packing is exact and both strategies store the same bits.
float halfGrid(float x) {
#ifdef HALF_TOWARD_ZERO
  float a = abs(x);
  if (isinf(x) || isnan(x)) return x;
  uint signBit = floatBitsToUint(x) & 0x80000000u;
  if (a >= 65536.0) return uintBitsToFloat(signBit | floatBitsToUint(65504.0));
  if (a < 6.103515625e-05)  // half denormals: multiples of 2^-24, scaled exactly
    return uintBitsToFloat(signBit | floatBitsToUint(trunc(a * 16777216.0) * (1.0 / 16777216.0)));
  return uintBitsToFloat(floatBitsToUint(x) & 0xffffe000u);
#else
  return x;
#endif
}

uint packHalfLikeTarget(vec2 v) { return packHalf2x16(vec2(halfGrid(v.x), halfGrid(v.y))); }
