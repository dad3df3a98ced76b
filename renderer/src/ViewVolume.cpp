#include "ViewVolume.h"

#include "gl/Textures.h"

namespace epivol {
bool ViewVolume::ensure(Layout layout, int width, int height, int views, bool depth) {
  if (allocated_ && layout == layout_ && width == width_ && height == height_ && views == views_ &&
      depth == hasDepth_)
    return false;
  layout_ = layout;
  width_ = width;
  height_ = height;
  views_ = views;
  hasDepth_ = depth;
  allocated_ = true;
  color_ = gl::Texture{gl::NoCreate};
  depth_ = gl::Texture{gl::NoCreate};
  colorLines_ = gl::Buffer{gl::NoCreate};
  depthLines_ = gl::Buffer{gl::NoCreate};
  if (layout == Layout::Lines) {
    auto make = [&](std::uint64_t bytesPerTexel) {
      gl::Buffer b;
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, b.id());
      glBufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(texels() * bytesPerTexel), nullptr,
                   GL_DYNAMIC_COPY);
      glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
      return b;
    };
    colorLines_ = make(8);
    if (depth) depthLines_ = make(4);
  } else {
    color_ = gl::makeTextureArray(GL_RGBA16F, texWidth(), texHeight(), texLayers());
    if (depth) depth_ = gl::makeTextureArray(GL_R32F, texWidth(), texHeight(), texLayers());
  }
  return true;
}

std::uint64_t ViewVolume::bytes() const {
  return texels() * 8 + (hasDepth_ ? texels() * 4 : 0);
}

}  // namespace epivol
