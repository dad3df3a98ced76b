#include "SceneRegistry.h"

#include <spdlog/spdlog.h>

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
      if (keep.contains(sceneName)) kept += resident.info.gpuBytes;
    }
    if (kept + needed > budget_) {
      throw RequestError(
          protocol::tooLargeError("scene \"" + name + "\" (queued renders need the other scenes)",
                                  needed, budget_ - kept, "bytes"));
    }
    // The kept frame goes first: it is only a shortcut for a request that may never come.
    if (frame_ && used_ + *frame_ + needed > budget_) {
      spdlog::info("dropping the kept frame ({} bytes) to fit \"{}\"", *frame_, name);
      frame_.reset();
      dropFrame = true;
    }
    // Evicting every scene outside `keep` leaves used_ == kept, so this loop always ends.
    while (used_ + frame_.value_or(0) + needed > budget_) {
      auto victim = scenes_.end();
      for (auto it = scenes_.begin(); it != scenes_.end(); ++it) {
        if (keep.contains(it->first)) continue;
        if (victim == scenes_.end() || it->second.lastUse < victim->second.lastUse) victim = it;
      }
      spdlog::info("evicting scene \"{}\" ({} bytes, least recently used) to fit \"{}\"",
                   victim->first, victim->second.info.gpuBytes, name);
      used_ -= victim->second.info.gpuBytes;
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

bool SceneRegistry::keepFrame(std::uint64_t bytes) {
  std::lock_guard lock(mutex_);
  frame_.reset();
  if (used_ + bytes > budget_) return false;
  frame_ = bytes;
  return true;
}

bool SceneRegistry::dropFrame(Renderer& renderer) {
  {
    std::lock_guard lock(mutex_);
    if (!frame_) return false;
    frame_.reset();
  }
  renderer.releaseFrameMemory();
  return true;
}

bool SceneRegistry::frameKept() const {
  std::lock_guard lock(mutex_);
  return frame_.has_value();
}

bool SceneRegistry::remove(Renderer& renderer, const std::string& name) {
  Renderer::SceneId id = 0;
  {
    std::lock_guard lock(mutex_);
    const auto it = scenes_.find(name);
    if (it == scenes_.end()) return false;
    id = it->second.id;
    used_ -= it->second.info.gpuBytes;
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
    frame_.reset();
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
