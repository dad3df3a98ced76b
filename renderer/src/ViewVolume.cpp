#include "ViewVolume.h"

namespace epivol {
namespace {

gl::Texture makeArray(GLenum format, int w, int h, int layers) {
  gl::Texture t;
  glBindTexture(GL_TEXTURE_2D_ARRAY, t.id());
  glTexStorage3D(GL_TEXTURE_2D_ARRAY, 1, format, w, h, layers);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glBindTexture(GL_TEXTURE_2D_ARRAY, 0);
  return t;
}

}  // namespace

bool ViewVolume::ensure(Layout layout, int width, int height, int views, bool depth) {
  if (color_ && layout == layout_ && width == width_ && height == height_ && views == views_ &&
      depth == hasDepth_)
    return false;
  layout_ = layout;
  width_ = width;
  height_ = height;
  views_ = views;
  hasDepth_ = depth;
  color_ = makeArray(GL_RGBA16F, texWidth(), texHeight(), texLayers());
  depth_ = depth ? makeArray(GL_R32F, texWidth(), texHeight(), texLayers()) : gl::Texture{gl::NoCreate};
  return true;
}

std::uint64_t ViewVolume::bytes() const {
  const std::uint64_t texels =
      static_cast<std::uint64_t>(texWidth()) * texHeight() * texLayers();
  return texels * 8 + (hasDepth_ ? texels * 4 : 0);
}

}  // namespace epivol
