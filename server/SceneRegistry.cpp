#include "SceneRegistry.h"

#include <spdlog/spdlog.h>

#include <utility>

#include "RequestError.h"

namespace epivol::server {

using protocol::ErrorCode;

ResidentScene SceneRegistry::use(const std::string& name) {
  std::lock_guard lock(mutex_);
  const auto it = scenes_.find(name);
  if (it == scenes_.end()) {
    throw RequestError(ErrorCode::NotFound, "no scene named \"" + name + "\" is loaded");
  }
  it->second.lastUse = ++clock_;
  return it->second;
}

std::string SceneRegistry::sourceOf(const std::string& name) const {
  std::lock_guard lock(mutex_);
  const auto it = scenes_.find(name);
  return it == scenes_.end() ? std::string() : it->second.source;
}

protocol::SceneInfo SceneRegistry::add(Renderer& renderer, const std::string& name,
                                       std::string source, const SceneData& scene,
                                       const std::set<std::string>& keep) {
  // The estimate is checked before anything is uploaded; the resident size counts afterwards.
  const std::uint64_t needed = scene.estimatedGpuBytes();
  std::vector<ResidentScene> evicted;
  bool dropFrame = false;
  {
    std::lock_guard lock(mutex_);
    if (needed > budget_) {
      throw RequestError(
          protocol::tooLargeError("scene \"" + name + "\"", needed, budget_, "bytes"));
    }
    std::uint64_t kept = 0;
    for (const auto& [sceneName, resident] : scenes_) {
      if (keep.contains(sceneName)) kept += resident.bytes();
    }
    if (kept + needed > budget_) {
      throw RequestError(
          protocol::tooLargeError("scene \"" + name + "\" (queued renders need the other scenes)",
                                  needed, budget_ - kept, "bytes"));
    }
    // Kept frames go first: they are only a shortcut for a request that may never come.
    if (used_ + framesBytes() + needed > budget_) {
      for (int lane = 0; lane < kLanes; ++lane) {
        if (!frames_[lane]) continue;
        spdlog::info("dropping the kept frame ({} bytes, {} lane) to fit \"{}\"", *frames_[lane],
                     laneName(static_cast<Lane>(lane)), name);
        frames_[lane].reset();
        if (static_cast<Lane>(lane) == Lane::Main) dropFrame = true;
        else smallFrameDropped_ = true;
      }
    }
    // Evicting every scene outside `keep` leaves used_ == kept, so this loop always ends.
    while (used_ + framesBytes() + needed > budget_) {
      auto victim = scenes_.end();
      for (auto it = scenes_.begin(); it != scenes_.end(); ++it) {
        if (keep.contains(it->first)) continue;
        if (victim == scenes_.end() || it->second.lastUse < victim->second.lastUse) victim = it;
      }
      spdlog::info("evicting scene \"{}\" ({} bytes, least recently used) to fit \"{}\"",
                   victim->first, victim->second.bytes(), name);
      used_ -= victim->second.bytes();
      evicted.push_back(std::move(victim->second));
      scenes_.erase(victim);
    }
  }
  // GL work happens outside the lock so the I/O thread's contains() never waits for an upload;
  // only this (the render) thread changes the map, so nothing can slip in between.
  if (dropFrame) renderer.releaseFrameMemory();
  for (const ResidentScene& resident : evicted) renderer.release(resident.id);
  const Renderer::SceneId id = renderer.makeResident(scene);
  const SceneStats stats = renderer.sceneStats(id);
  ResidentScene resident{
      {name, stats.triangles, stats.gpuBytes}, id, stats.bounds, scene.viewHint, std::move(source), 0};
  std::lock_guard lock(mutex_);
  resident.lastUse = ++clock_;
  used_ += stats.gpuBytes;
  scenes_.emplace(name, resident);
  return resident.info;
}

bool SceneRegistry::offerToSmallLane(const std::string& name,
                                     std::shared_ptr<const SceneData> scene,
                                     std::uint64_t maxBytes) {
  if (!scene || scene->estimatedGpuBytes() > maxBytes) return false;
  std::lock_guard lock(mutex_);
  const auto it = scenes_.find(name);
  if (it == scenes_.end()) return false;
  const std::uint64_t copy = scene->estimatedGpuBytes();
  if (used_ + framesBytes() + copy > budget_) return false;  // the main thread renders it
  used_ += copy;
  it->second.copyBytes = copy;
  it->second.smallLane = true;
  it->second.hostCopy = std::move(scene);
  return true;
}

bool SceneRegistry::onSmallLane(const std::string& name) const {
  std::lock_guard lock(mutex_);
  const auto it = scenes_.find(name);
  return it == scenes_.end() || it->second.smallLane;
}

std::vector<std::pair<Renderer::SceneId, std::shared_ptr<const SceneData>>>
SceneRegistry::takeHostCopies() {
  std::lock_guard lock(mutex_);
  std::vector<std::pair<Renderer::SceneId, std::shared_ptr<const SceneData>>> copies;
  for (auto& [name, resident] : scenes_) {
    if (resident.hostCopy) copies.emplace_back(resident.id, std::move(resident.hostCopy));
    resident.hostCopy.reset();
  }
  return copies;
}

void SceneRegistry::leaveSmallLane(Renderer::SceneId id) {
  std::lock_guard lock(mutex_);
  for (auto& [name, resident] : scenes_) {
    if (resident.id != id) continue;
    resident.smallLane = false;
    used_ -= resident.copyBytes;
    resident.copyBytes = 0;
  }
}

std::set<Renderer::SceneId> SceneRegistry::residentIds() const {
  std::lock_guard lock(mutex_);
  std::set<Renderer::SceneId> ids;
  for (const auto& [name, resident] : scenes_) ids.insert(resident.id);
  return ids;
}

std::uint64_t SceneRegistry::framesBytes() const {
  std::uint64_t bytes = 0;
  for (const auto& frame : frames_) bytes += frame.value_or(0);
  return bytes;
}

bool SceneRegistry::keepFrame(Lane lane, std::uint64_t bytes) {
  std::lock_guard lock(mutex_);
  auto& frame = frames_[static_cast<int>(lane)];
  frame.reset();
  if (used_ + framesBytes() + bytes > budget_) return false;
  frame = bytes;
  return true;
}

bool SceneRegistry::dropFrame(Lane lane, Renderer& renderer) {
  {
    std::lock_guard lock(mutex_);
    auto& frame = frames_[static_cast<int>(lane)];
    if (!frame) return false;
    frame.reset();
  }
  renderer.releaseFrameMemory();
  return true;
}

bool SceneRegistry::frameKept(Lane lane) const {
  std::lock_guard lock(mutex_);
  return frames_[static_cast<int>(lane)].has_value();
}

bool SceneRegistry::takeFrameDrop() {
  std::lock_guard lock(mutex_);
  return std::exchange(smallFrameDropped_, false);
}

bool SceneRegistry::remove(Renderer& renderer, const std::string& name) {
  Renderer::SceneId id = 0;
  {
    std::lock_guard lock(mutex_);
    const auto it = scenes_.find(name);
    if (it == scenes_.end()) return false;
    id = it->second.id;
    used_ -= it->second.bytes();
    scenes_.erase(it);
  }
  renderer.release(id);
  return true;
}

void SceneRegistry::clear(Renderer& renderer) {
  std::map<std::string, ResidentScene> released;
  {
    std::lock_guard lock(mutex_);
    released.swap(scenes_);
    used_ = 0;
    for (auto& frame : frames_) frame.reset();
  }
  for (const auto& [name, resident] : released) renderer.release(resident.id);
}

std::vector<protocol::SceneInfo> SceneRegistry::list() const {
  std::lock_guard lock(mutex_);
  std::vector<protocol::SceneInfo> out;
  for (const auto& [name, resident] : scenes_) out.push_back(resident.info);
  return out;
}

bool SceneRegistry::contains(const std::string& name) const {
  std::lock_guard lock(mutex_);
  return scenes_.contains(name);
}

std::size_t SceneRegistry::size() const {
  std::lock_guard lock(mutex_);
  return scenes_.size();
}

}  // namespace epivol::server
