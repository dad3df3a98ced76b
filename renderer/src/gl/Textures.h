#pragma once
// Immutable-storage textures with nearest filtering and clamped edges: what every render target
// and intermediate buffer of the pipelines uses.
#include "gl/Objects.h"

namespace epivol::gl {

Texture makeTexture2D(GLenum format, int width, int height);
Texture makeTextureArray(GLenum format, int width, int height, int layers);
// Layer `layer` of a 2-D array texture as a 2-D texture (glTextureView), sampled like the rest.
Texture makeLayerView(const Texture& array, GLenum format, int layer);
// Texture 2-D `texture` (immutable storage) seen as a 2-D array of one layer.
Texture makeArrayView(const Texture& texture, GLenum format);
// A buffer texture over `buffer` (GL_TEXTURE_BUFFER), for image loads and stores of its texels.
Texture makeBufferTexture(const Buffer& buffer, GLenum format);
// Attaches `texture` as the only colour target of `fbo` (bound afterwards) and checks it.
void bindSingleTarget(const Framebuffer& fbo, const Texture& texture, const char* what);

}  // namespace epivol::gl
