#pragma once
// Move-only owners for GL object names, one type per object kind (STYLE.md: Magnum's model).
// The constructor creates; NoCreate makes an empty one; release() hands the name back; the
// destructor deletes. Raw names never leave renderer/src.
#include <utility>

#include "gl/Gl.h"

namespace epivol::gl {

enum class Kind { Buffer, Texture, Framebuffer, VertexArray, Query, TransformFeedback, Program };

GLuint createObject(Kind kind);
void deleteObject(Kind kind, GLuint id);

struct NoCreateT {};
inline constexpr NoCreateT NoCreate{};

template <Kind K>
class Object {
 public:
  Object() : id_(createObject(K)) {}
  explicit Object(NoCreateT) {}
  ~Object() { reset(); }
  Object(const Object&) = delete;
  Object& operator=(const Object&) = delete;
  Object(Object&& other) noexcept : id_(std::exchange(other.id_, 0)) {}
  Object& operator=(Object&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, 0);
    }
    return *this;
  }

  static Object wrap(GLuint id) {
    Object o{NoCreate};
    o.id_ = id;
    return o;
  }
  GLuint release() { return std::exchange(id_, 0); }
  GLuint id() const { return id_; }
  explicit operator bool() const { return id_ != 0; }
  void reset() {
    if (id_) deleteObject(K, id_);
    id_ = 0;
  }

 private:
  GLuint id_ = 0;
};

using Buffer = Object<Kind::Buffer>;
using Texture = Object<Kind::Texture>;
using Framebuffer = Object<Kind::Framebuffer>;
using VertexArray = Object<Kind::VertexArray>;
using Query = Object<Kind::Query>;
using TransformFeedback = Object<Kind::TransformFeedback>;
using ProgramObject = Object<Kind::Program>;

}  // namespace epivol::gl
