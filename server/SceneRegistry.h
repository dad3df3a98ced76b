#pragma once
// The scenes resident on the GPU, by the names clients gave them, within a byte budget: loading
// a scene that does not fit evicts the least recently used ones first, never one that a queued
// render names. Methods that take the Renderer make GL calls and belong to the render thread;
// contains() and size() serve the I/O thread. All state sits under one mutex.
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <optional>
#include <string>
#include <vector>

#include "Lane.h"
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
  // The small lane (RenderWorker) renders from its own copy: the host data waits here until it
  // has uploaded it. A scene without a copy (too large, or no small lane) is rendered by the
  // main thread only.
  bool smallLane = false;
  std::shared_ptr<const SceneData> hostCopy;
  std::uint64_t copyBytes = 0;  // the small lane's copy on the GPU, counted in the budget
  std::uint64_t bytes() const { return info.gpuBytes + copyBytes; }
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
  // The last frame each render thread keeps for reuse (its volume, targets: `bytes` of GPU
  // memory) counts in the same budget. keepFrame is false, and nothing is kept, when the frame
  // does not fit beside the resident scenes and the other lane's frame. add() drops kept frames
  // before it evicts any scene: the main lane's at once (Renderer::releaseFrameMemory), the
  // small lane's by telling that lane (takeFrameDrop), whose renderer only it may call;
  // frameKept() says whether a lane's frame is still there.
  bool keepFrame(Lane lane, std::uint64_t bytes);
  // Releases the lane's kept frame (`renderer` is that lane's); false (and no GL call) when none
  // was kept.
  bool dropFrame(Lane lane, Renderer& renderer);
  bool frameKept(Lane lane) const;
  // Small lane: whether add() dropped its kept frame since the last call (it releases it then).
  bool takeFrameDrop();

  // The small lane may render `name` from a copy of `scene`, which it uploads later
  // (takeHostCopy); the copy counts in the budget. False, and nothing kept, when the scene is
  // larger than `maxBytes` or its copy does not fit the budget beside what is resident.
  bool offerToSmallLane(const std::string& name, std::shared_ptr<const SceneData> scene,
                        std::uint64_t maxBytes);
  // Whether the small lane may render `name`: it has or will have a copy, or there is no such
  // scene (the render ends NOT_FOUND wherever it runs).
  bool onSmallLane(const std::string& name) const;
  // Hands over the host copies still waiting, with the resident id they belong to.
  std::vector<std::pair<Renderer::SceneId, std::shared_ptr<const SceneData>>> takeHostCopies();
  // The small lane could not copy the scene with this id: the main thread renders it.
  void leaveSmallLane(Renderer::SceneId id);
  // The ids of the scenes resident now (a copy of any other can go).
  std::set<Renderer::SceneId> residentIds() const;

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
  std::optional<std::uint64_t> frames_[kLanes];  // bytes of each lane's kept frame, if any
  bool smallFrameDropped_ = false;
  std::uint64_t framesBytes() const;  // under the lock
  std::uint64_t clock_ = 0;  // LRU order: bumped by every add and use
};

}  // namespace epivol::server
