#pragma once
// Shader sources embedded at build time. EPIVOL_SHADER_DIR, when set, makes source() read the
// file from that folder instead, so shaders can be edited without rebuilding.
#include <string>
#include <string_view>
#include <vector>

namespace epivol::shaders {

// The source of `name` (e.g. "gbuffer.frag.glsl"); throws std::runtime_error naming the file
// when there is no such shader.
std::string source(std::string_view name);

// Every embedded shader name, sorted.
std::vector<std::string> names();

}  // namespace epivol::shaders
