#include "SceneSource.h"

#include <algorithm>
#include <string_view>
#include <system_error>

#include "RequestError.h"
#include "epivol/Error.h"

namespace epivol::server {
namespace {

namespace fs = std::filesystem;
using protocol::ErrorCode;
using protocol::LoadSceneRequest;

// Every loader failure is the scene's fault here: the source itself was checked already. The
// loader names files by absolute path; the client only knows paths under the scene root, and
// has no business learning where that root is, so the root is cut from the message.
template <class Load>
std::function<SceneData()> badRequestOnError(Load load, std::string root = {}) {
  return [load = std::move(load), root = std::move(root)] {
    try {
      return load();
    } catch (const Error& e) {
      std::string message = e.what();
      if (!root.empty()) {
        const std::string prefix = root.back() == '/' ? root : root + "/";
        for (std::size_t at; (at = message.find(prefix)) != std::string::npos;)
          message.erase(at, prefix.size());
        for (std::size_t at; (at = message.find(root)) != std::string::npos;)
          message.replace(at, root.size(), "<scene root>");
      }
      throw RequestError(ErrorCode::BadRequest, message);
    }
  };
}

bool isInside(const fs::path& path, const fs::path& root) {
  const auto [rootEnd, pathIt] = std::mismatch(root.begin(), root.end(), path.begin(), path.end());
  return rootEnd == root.end();
}

}  // namespace

fs::path resolveUnderRoot(const fs::path& sceneRoot, const std::string& relative) {
  std::error_code error;
  const fs::path resolved = fs::weakly_canonical(sceneRoot / relative, error);
  if (error) {
    throw RequestError(ErrorCode::NotFound,
                       "cannot resolve path \"" + relative + "\": " + error.message());
  }
  if (!isInside(resolved, sceneRoot)) {
    throw RequestError(ErrorCode::Forbidden,
                       "path \"" + relative + "\" leaves the scene root (through a symlink)");
  }
  if (!fs::is_regular_file(resolved, error)) {
    throw RequestError(ErrorCode::NotFound,
                       "no scene file \"" + relative + "\" under the scene root");
  }
  return resolved;
}

SceneSource resolveSceneSource(const LoadSceneRequest& request,
                               std::span<const std::uint8_t> payload,
                               const std::optional<fs::path>& sceneRoot) {
  if (const auto* file = std::get_if<LoadSceneRequest::FromPath>(&request.source)) {
    if (!sceneRoot) {
      throw RequestError(ErrorCode::Forbidden,
                         "loading scenes by path is off: epivold runs without --scene-root");
    }
    fs::path path = resolveUnderRoot(*sceneRoot, file->path);
    std::string key = "path:" + path.string();
    return {std::move(key), badRequestOnError([path = std::move(path)] { return loadGltf(path); },
                                              sceneRoot->string())};
  }
  if (const auto* builtin = std::get_if<LoadSceneRequest::Builtin>(&request.source)) {
    const auto names = builtinSceneNames();
    if (std::find(names.begin(), names.end(), builtin->builtin) == names.end()) {
      std::string known;
      for (const auto& name : names) known += (known.empty() ? "" : ", ") + name;
      throw RequestError(ErrorCode::BadRequest,
                         "builtin must be one of " + known + ", got \"" + builtin->builtin + "\"");
    }
    // 1 is the generator's default, as protocol/README.md documents for an absent detail.
    const int detail = builtin->detail.value_or(1);
    std::string key = "builtin:" + builtin->builtin + ":" + std::to_string(detail);
    return {std::move(key), badRequestOnError([name = builtin->builtin, detail] {
              return builtinScene(name, detail);
            })};
  }
  const std::string_view bytes(reinterpret_cast<const char*>(payload.data()), payload.size());
  std::string key = "glb:" + std::to_string(payload.size()) + ":" +
                    std::to_string(std::hash<std::string_view>{}(bytes));
  return {std::move(key), badRequestOnError([payload, name = request.name] {
            return loadGltfFromMemory(payload, "uploaded scene \"" + name + "\"");
          })};
}

}  // namespace epivol::server
