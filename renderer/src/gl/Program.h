#pragma once
// Shader programs built from the embedded GLSL files. A variant is the same files with extra
// #defines prepended; `#include "file.glsl"` lines are expanded from the same embedded set.
#include <map>
#include <string_view>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "gl/Objects.h"

namespace epivol::gl {

struct ShaderStage {
  GLenum type;       // GL_VERTEX_SHADER, ...
  std::string file;  // name in shaders/, e.g. "gbuffer.vert.glsl"
};

struct ProgramDesc {
  std::vector<ShaderStage> stages;
  std::vector<std::string> defines;           // "NAME" or "NAME VALUE"
  std::vector<std::string> feedbackVaryings;  // transform feedback outputs, interleaved
};

// Whether `source` declares a uniform called `name` (on a line with `uniform` before the name).
bool declaresUniform(const std::string& source, std::string_view name);

class Program {
 public:
  // Compiles and links; throws epivol::Error with the file names and the GL info log.
  explicit Program(const ProgramDesc& desc);
  void use() const { glUseProgram(program_.id()); }
  // -1 when declared but optimised away; throws epivol::Error when no stage declares the name,
  // so a misspelt uniform fails at its first use instead of being set silently nowhere.
  GLint uniform(const char* name) const;
  // Whether a stage declares the uniform, the answer kept (a scan of the whole source, about
  // 10 us for the compute interpolator's, made for every dispatch before).
  bool declares(std::string_view name) const;

  void set(const char* name, int v) const;
  void set(const char* name, float v) const;
  void set(const char* name, const glm::vec2& v) const;
  void set(const char* name, const glm::vec3& v) const;
  void set(const char* name, const glm::vec4& v) const;
  void set(const char* name, const glm::ivec2& v) const;
  void set(const char* name, const glm::uvec3& v) const;
  void set(const char* name, const glm::mat3& v) const;
  void set(const char* name, const glm::mat4& v) const;

 private:
  ProgramObject program_;
  std::string names_;   // the stage files, for messages
  std::string source_;  // every stage after preprocessing, to tell absent from optimised away
  mutable std::map<std::string, GLint, std::less<>> uniforms_;
  mutable std::map<std::string, bool, std::less<>> declared_;
};

// Expands `#include "name"` lines (one level deep is enough for our files, but nesting works)
// and inserts the defines after the #version line. Exposed for tests.
std::string preprocessShader(const std::string& file, const std::vector<std::string>& defines);

}  // namespace epivol::gl
