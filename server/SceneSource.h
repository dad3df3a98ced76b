#pragma once
// Where a load_scene gets its scene from: a file under the scene root, a procedural builtin, or
// the uploaded .glb. Resolving (cheap, all checks) is separate from loading (reads and parses),
// so a retried load of the same source can be answered from the resident scene.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>

#include "epivol/Scene.h"
#include "epivol/protocol/Messages.h"

namespace epivol::server {

struct SceneSource {
  std::string key;                  // equal keys name the same scene, e.g. "builtin:atrium:1"
  std::function<SceneData()> load;  // RequestError BAD_REQUEST for a malformed scene
};

// RequestError FORBIDDEN for a path that leaves the scene root (symlinks followed) or when
// there is no scene root, NOT_FOUND for a missing file, BAD_REQUEST for an unknown builtin.
// `payload` must outlive the returned load function.
SceneSource resolveSceneSource(const protocol::LoadSceneRequest& request,
                               std::span<const std::uint8_t> payload,
                               const std::optional<std::filesystem::path>& sceneRoot);

// `relative` resolved under the canonical `sceneRoot`, with every symlink followed; throws
// RequestError FORBIDDEN when the result is not inside the root, NOT_FOUND when it is no file.
std::filesystem::path resolveUnderRoot(const std::filesystem::path& sceneRoot,
                                       const std::string& relative);

}  // namespace epivol::server
