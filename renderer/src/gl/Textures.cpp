#include "gl/Textures.h"

namespace epivol::gl {
namespace {

Texture make(GLenum target, GLenum format, int width, int height, int layers) {
  Texture t;
  glBindTexture(target, t.id());
  if (target == GL_TEXTURE_2D_ARRAY)
    glTexStorage3D(target, 1, format, width, height, layers);
  else
    glTexStorage2D(target, 1, format, width, height);
  glTexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glBindTexture(target, 0);
  return t;
}

}  // namespace

Texture makeTexture2D(GLenum format, int width, int height) {
  return make(GL_TEXTURE_2D, format, width, height, 1);
}

Texture makeTextureArray(GLenum format, int width, int height, int layers) {
  return make(GL_TEXTURE_2D_ARRAY, format, width, height, layers);
}

}  // namespace epivol::gl
