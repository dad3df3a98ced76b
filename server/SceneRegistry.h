#pragma once
// The scenes resident on the GPU, by the names clients gave them, within a byte budget: loading
// a scene that does not fit evicts the least recently used ones first, never one that a queued
// render names. Methods that take the Renderer make GL calls and belong to the render thread;
// contains() and size() serve the I/O thread. All state sits under one mutex.
#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <optional>
#include <string>
#include <vector>

#include "epivol/Renderer.h"
#include "epivol/protocol/Messages.h"

namespace epivol::server {

struct ResidentScene {
  protocol::SceneInfo info;
  Renderer::SceneId id = 0;
  Bounds bounds;
  std::optional<ViewHint> viewHint;  // the scene's own default camera, when it has one
  std::string source;  // what it was loaded from, e.g. "builtin:atrium:1"
  std::uint64_t lastUse = 0;
};

class SceneRegistry {
 public:
  explicit SceneRegistry(std::uint64_t budgetBytes) : budget_(budgetBytes) {}

  // The scene called `name`, marked as just used; RequestError NOT_FOUND when there is none.
  ResidentScene use(const std::string& name);
  // What `name` was loaded from, or empty when no scene has that name.
  std::string sourceOf(const std::string& name) const;

  // Makes `scene` resident as `name`. RequestError TOO_LARGE when it cannot fit the budget even
  // after evicting every scene outside `keep`. The name must be free.
  protocol::SceneInfo add(Renderer& renderer, const std::string& name, std::string source,
                          const SceneData& scene, const std::set<std::string>& keep);
  // The last frame the render thread keeps for reuse (its volume, targets: `bytes` of GPU
  // memory) counts in the same budget. keepFrame is false, and nothing is kept, when the frame
  // does not fit beside the resident scenes. add() drops a kept frame before it evicts any
  // scene (Renderer::releaseFrameMemory); frameKept() says whether it is still there.
  bool keepFrame(std::uint64_t bytes);
  // Releases the kept frame's memory; false (and no GL call) when none was kept.
  bool dropFrame(Renderer& renderer);
  bool frameKept() const;

  // Whether a scene called `name` was there to release.
  bool remove(Renderer& renderer, const std::string& name);
  void clear(Renderer& renderer);

  std::vector<protocol::SceneInfo> list() const;  // by name
  bool contains(const std::string& name) const;
  std::size_t size() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, ResidentScene> scenes_;
  std::uint64_t budget_;
  std::uint64_t used_ = 0;
  std::optional<std::uint64_t> frame_;  // bytes of the kept frame, when there is one
  std::uint64_t clock_ = 0;  // LRU order: bumped by every add and use
};

}  // namespace epivol::server
