#pragma once
// Immutable-storage textures with nearest filtering and clamped edges: what every render target
// and intermediate buffer of the pipelines uses.
#include "gl/Objects.h"

namespace epivol::gl {

Texture makeTexture2D(GLenum format, int width, int height);
Texture makeTextureArray(GLenum format, int width, int height, int layers);

}  // namespace epivol::gl
