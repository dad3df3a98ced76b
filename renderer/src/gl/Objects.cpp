#include "gl/Objects.h"

namespace epivol::gl {

GLuint createObject(Kind kind) {
  GLuint id = 0;
  switch (kind) {
    case Kind::Buffer: glGenBuffers(1, &id); break;
    case Kind::Texture: glGenTextures(1, &id); break;
    case Kind::Framebuffer: glGenFramebuffers(1, &id); break;
    case Kind::VertexArray: glGenVertexArrays(1, &id); break;
    case Kind::Query: glGenQueries(1, &id); break;
    case Kind::TransformFeedback: glGenTransformFeedbacks(1, &id); break;
    case Kind::Program: id = glCreateProgram(); break;
  }
  return id;
}

void deleteObject(Kind kind, GLuint id) {
  switch (kind) {
    case Kind::Buffer: glDeleteBuffers(1, &id); break;
    case Kind::Texture: glDeleteTextures(1, &id); break;
    case Kind::Framebuffer: glDeleteFramebuffers(1, &id); break;
    case Kind::VertexArray: glDeleteVertexArrays(1, &id); break;
    case Kind::Query: glDeleteQueries(1, &id); break;
    case Kind::TransformFeedback: glDeleteTransformFeedbacks(1, &id); break;
    case Kind::Program: glDeleteProgram(id); break;
  }
}

}  // namespace epivol::gl
