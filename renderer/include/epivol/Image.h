#pragma once
// CPU images. Rows are stored top-down (row 0 is the top of the picture), as image files are.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace epivol {

// 8-bit RGBA, sRGB-encoded colour, straight alpha.
struct Image8 {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;  // width * height * 4

  std::uint8_t* pixel(int x, int y) { return rgba.data() + (static_cast<std::size_t>(y) * width + x) * 4; }
  const std::uint8_t* pixel(int x, int y) const {
    return rgba.data() + (static_cast<std::size_t>(y) * width + x) * 4;
  }
};

// Linear-light float RGBA, with an optional depth plane (view-space distance along the view
// axis, +inf where nothing was hit).
struct ImageF {
  int width = 0;
  int height = 0;
  std::vector<float> rgba;   // width * height * 4
  std::vector<float> depth;  // empty, or width * height

  float* pixel(int x, int y) { return rgba.data() + (static_cast<std::size_t>(y) * width + x) * 4; }
  const float* pixel(int x, int y) const {
    return rgba.data() + (static_cast<std::size_t>(y) * width + x) * 4;
  }
  bool hasDepth() const { return !depth.empty(); }
};

}  // namespace epivol
