#include "epivol/shaders/Sources.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace epivol::shaders {
namespace detail {
extern const std::pair<std::string_view, std::string_view> kEmbedded[];
extern const int kEmbeddedCount;
}  // namespace detail

std::string source(std::string_view name) {
  if (const char* dir = std::getenv("EPIVOL_SHADER_DIR"); dir && *dir) {
    std::ifstream in(std::string(dir) + "/" + std::string(name));
    if (in) {
      std::ostringstream ss;
      ss << in.rdbuf();
      return ss.str();
    }
  }
  for (int i = 0; i < detail::kEmbeddedCount; ++i)
    if (detail::kEmbedded[i].first == name) return std::string(detail::kEmbedded[i].second);
  throw std::runtime_error("shaders::source: no shader named '" + std::string(name) + "'");
}

std::vector<std::string> names() {
  std::vector<std::string> out;
  for (int i = 0; i < detail::kEmbeddedCount; ++i) out.emplace_back(detail::kEmbedded[i].first);
  return out;
}

}  // namespace epivol::shaders
