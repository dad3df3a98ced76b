#include "gl/Textures.h"

#include <string>

#include "epivol/Error.h"

namespace epivol::gl {
namespace {

void nearestClamped(GLenum target) {
  glTexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

Texture make(GLenum target, GLenum format, int width, int height, int layers) {
  Texture t;
  glBindTexture(target, t.id());
  if (target == GL_TEXTURE_2D_ARRAY)
    glTexStorage3D(target, 1, format, width, height, layers);
  else
    glTexStorage2D(target, 1, format, width, height);
  nearestClamped(target);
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

Texture makeLayerView(const Texture& array, GLenum format, int layer) {
  Texture t;
  glTextureView(t.id(), GL_TEXTURE_2D, array.id(), format, 0, 1, static_cast<GLuint>(layer), 1);
  glBindTexture(GL_TEXTURE_2D, t.id());
  nearestClamped(GL_TEXTURE_2D);
  glBindTexture(GL_TEXTURE_2D, 0);
  return t;
}

Texture makeArrayView(const Texture& texture, GLenum format) {
  Texture t;
  glTextureView(t.id(), GL_TEXTURE_2D_ARRAY, texture.id(), format, 0, 1, 0, 1);
  glBindTexture(GL_TEXTURE_2D_ARRAY, t.id());
  nearestClamped(GL_TEXTURE_2D_ARRAY);
  glBindTexture(GL_TEXTURE_2D_ARRAY, 0);
  return t;
}

Texture makeBufferTexture(const Buffer& buffer, GLenum format) {
  Texture t;
  glBindTexture(GL_TEXTURE_BUFFER, t.id());
  glTexBuffer(GL_TEXTURE_BUFFER, format, buffer.id());
  glBindTexture(GL_TEXTURE_BUFFER, 0);
  return t;
}

void bindSingleTarget(const Framebuffer& fbo, const Texture& texture, const char* what) {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  glFramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, texture.id(), 0);
  const GLenum buf = GL_COLOR_ATTACHMENT0;
  glDrawBuffers(1, &buf);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw Error(std::string(what) + ": framebuffer incomplete (status 0x" + std::to_string(status) + ")");
}

}  // namespace epivol::gl
