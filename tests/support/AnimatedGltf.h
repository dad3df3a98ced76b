#pragma once
// A small animated glTF built in memory, for the animation tests: a unit quad (two triangles)
// under a parent node whose translation moves LINEAR from (0,0,0) at t=0 to (2,0,0) at t=1,
// and a child node holding the mesh whose rotation turns 90 degrees about z, LINEAR over
// 0..1 (slerp), and whose scale STEPs from 1 to 2 at t=0.5. The buffer is a data URI.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace epivol::test {

inline std::string base64Of(const std::vector<std::uint8_t>& bytes) {
  static constexpr char kChars[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = bytes.size() - i < 3 ? bytes.size() - i : 3;
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? bytes[i + k] : 0);
    for (std::size_t k = 0; k < 4; ++k) out += k <= n ? kChars[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

inline std::string animatedGltf(const std::string& animationName = "move") {
  using nlohmann::json;
  std::vector<std::uint8_t> bin;
  json views = json::array(), accessors = json::array();
  auto add = [&](const std::vector<float>& v, const char* type, int count, bool bounds = false) {
    const std::size_t at = bin.size();
    bin.resize(at + v.size() * 4);
    std::memcpy(bin.data() + at, v.data(), v.size() * 4);
    views.push_back({{"buffer", 0}, {"byteOffset", at}, {"byteLength", v.size() * 4}});
    json a = {{"bufferView", views.size() - 1}, {"componentType", 5126}, {"count", count}, {"type", type}};
    if (bounds) {
      a["min"] = {-0.5, -0.5, 0};
      a["max"] = {0.5, 0.5, 0};
    }
    accessors.push_back(a);
    return int(accessors.size()) - 1;
  };
  const int pos = add({-0.5f, -0.5f, 0, 0.5f, -0.5f, 0, 0.5f, 0.5f, 0, -0.5f, -0.5f, 0, 0.5f, 0.5f, 0, -0.5f, 0.5f, 0},
                      "VEC3", 6, true);
  const int t2 = add({0.0f, 1.0f}, "SCALAR", 2);
  const int tr = add({0, 0, 0, 2, 0, 0}, "VEC3", 2);
  const float s = 0.70710678f;
  const int rot = add({0, 0, 0, 1, 0, 0, s, s}, "VEC4", 2);
  const int t3 = add({0.0f, 0.5f}, "SCALAR", 2);
  const int sc = add({1, 1, 1, 2, 2, 2}, "VEC3", 2);
  json doc = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"name", "parent"}, {"children", {1}}}, {{"name", "quad"}, {"mesh", 0}}}},
      {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", pos}}}}}}}}},
      {"buffers", {{{"byteLength", bin.size()},
                    {"uri", "data:application/octet-stream;base64," + base64Of(bin)}}}},
      {"bufferViews", views},
      {"accessors", accessors},
      {"animations",
       {{{"name", animationName},
         {"samplers",
          {{{"input", t2}, {"output", tr}, {"interpolation", "LINEAR"}},
           {{"input", t2}, {"output", rot}, {"interpolation", "LINEAR"}},
           {{"input", t3}, {"output", sc}, {"interpolation", "STEP"}}}},
         {"channels",
          {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}},
           {{"sampler", 1}, {"target", {{"node", 1}, {"path", "rotation"}}}},
           {{"sampler", 2}, {"target", {{"node", 1}, {"path", "scale"}}}}}}}}}};
  return doc.dump();
}

}  // namespace epivol::test
