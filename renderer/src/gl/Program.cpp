#include "gl/Program.h"

#include <cctype>
#include <sstream>

#include <glm/gtc/type_ptr.hpp>

#include "epivol/Error.h"
#include "epivol/shaders/Sources.h"

namespace epivol::gl {
namespace {

std::string expandIncludes(const std::string& file, int depth) {
  if (depth > 8) throw Error("shader " + file + ": #include nested too deep");
  std::istringstream in(shaders::source(file));
  std::ostringstream out;
  std::string line;
  while (std::getline(in, line)) {
    const auto pos = line.find("#include \"");
    if (pos != std::string::npos && line.find_first_not_of(" \t") == pos) {
      const auto start = pos + 10;
      const auto end = line.find('"', start);
      out << expandIncludes(line.substr(start, end - start), depth + 1) << "\n";
    } else {
      out << line << "\n";
    }
  }
  return out.str();
}

}  // namespace

bool declaresUniform(const std::string& source, std::string_view name) {
  auto ident = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
  for (size_t at = source.find(name); at != std::string::npos; at = source.find(name, at + 1)) {
    const size_t end = at + name.size();
    if ((at > 0 && ident(source[at - 1])) || (end < source.size() && ident(source[end]))) continue;
    const size_t line = source.rfind('\n', at);
    const std::string_view head(source.data() + (line == std::string::npos ? 0 : line + 1),
                                at - (line == std::string::npos ? 0 : line + 1));
    if (head.find("uniform") != std::string_view::npos) return true;
  }
  return false;
}

std::string preprocessShader(const std::string& file, const std::vector<std::string>& defines) {
  std::string src = expandIncludes(file, 0);
  std::string prelude;
  for (const auto& d : defines) prelude += "#define " + d + "\n";
  const auto version = src.find("#version");
  if (version == std::string::npos) throw Error("shader " + file + ": no #version line");
  const auto eol = src.find('\n', version);
  src.insert(eol + 1, prelude + "#line 2\n");
  return src;
}

Program::Program(const ProgramDesc& desc) {
  std::vector<GLuint> shaders;
  std::string names;
  auto cleanup = [&] {
    for (GLuint s : shaders) glDeleteShader(s);
  };
  for (const auto& stage : desc.stages) {
    names += (names.empty() ? "" : " + ") + stage.file;
    const std::string src = preprocessShader(stage.file, desc.defines);
    source_ += src;
    GLuint s = glCreateShader(stage.type);
    shaders.push_back(s);
    const char* p = src.c_str();
    glShaderSource(s, 1, &p, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      GLint len = 0;
      glGetShaderiv(s, GL_INFO_LOG_LENGTH, &len);
      std::string log(static_cast<size_t>(std::max(len, 1)), '\0');
      glGetShaderInfoLog(s, len, nullptr, log.data());
      cleanup();
      throw Error("shader " + stage.file + " failed to compile:\n" + log);
    }
    glAttachShader(program_.id(), s);
  }
  if (!desc.feedbackVaryings.empty()) {
    std::vector<const char*> v;
    for (const auto& n : desc.feedbackVaryings) v.push_back(n.c_str());
    glTransformFeedbackVaryings(program_.id(), static_cast<GLsizei>(v.size()), v.data(),
                                GL_INTERLEAVED_ATTRIBS);
  }
  names_ = names;
  glLinkProgram(program_.id());
  cleanup();
  GLint ok = 0;
  glGetProgramiv(program_.id(), GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetProgramiv(program_.id(), GL_INFO_LOG_LENGTH, &len);
    std::string log(static_cast<size_t>(std::max(len, 1)), '\0');
    glGetProgramInfoLog(program_.id(), len, nullptr, log.data());
    throw Error("program " + names + " failed to link:\n" + log);
  }
}

bool Program::declares(std::string_view name) const {
  auto it = declared_.find(name);
  if (it == declared_.end()) it = declared_.emplace(std::string(name), declaresUniform(source_, name)).first;
  return it->second;
}

GLint Program::uniform(const char* name) const {
  auto it = uniforms_.find(name);
  if (it != uniforms_.end()) return it->second;
  const GLint loc = glGetUniformLocation(program_.id(), name);
  if (loc < 0 && !declares(name))
    throw Error("program " + names_ + " has no uniform '" + name + "'");
  uniforms_.emplace(name, loc);
  return loc;
}

void Program::set(const char* n, int v) const { glUniform1i(uniform(n), v); }
void Program::set(const char* n, float v) const { glUniform1f(uniform(n), v); }
void Program::set(const char* n, const glm::vec2& v) const { glUniform2fv(uniform(n), 1, glm::value_ptr(v)); }
void Program::set(const char* n, const glm::vec3& v) const { glUniform3fv(uniform(n), 1, glm::value_ptr(v)); }
void Program::set(const char* n, const glm::vec4& v) const { glUniform4fv(uniform(n), 1, glm::value_ptr(v)); }
void Program::set(const char* n, const glm::ivec2& v) const { glUniform2iv(uniform(n), 1, glm::value_ptr(v)); }
void Program::set(const char* n, const glm::uvec3& v) const { glUniform3uiv(uniform(n), 1, glm::value_ptr(v)); }
void Program::set(const char* n, const glm::mat3& v) const {
  glUniformMatrix3fv(uniform(n), 1, GL_FALSE, glm::value_ptr(v));
}
void Program::set(const char* n, const glm::mat4& v) const {
  glUniformMatrix4fv(uniform(n), 1, GL_FALSE, glm::value_ptr(v));
}

}  // namespace epivol::gl
