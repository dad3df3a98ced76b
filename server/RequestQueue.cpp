#include "RequestQueue.h"

#include <algorithm>
#include <cstdint>
#include <variant>

namespace epivol::server {

protocol::ErrorInfo stopError(StopReason reason) {
  using protocol::ErrorCode;
  switch (reason) {
    case StopReason::Cancelled:
      return protocol::makeError(ErrorCode::Cancelled, "cancelled by a cancel request");
    case StopReason::ClientGone:
      return protocol::makeError(ErrorCode::Cancelled, "cancelled: the client disconnected");
    case StopReason::ShuttingDown:
      return protocol::makeError(ErrorCode::ShuttingDown, "epivold is shutting down");
    case StopReason::ReplyQueueFull:
      return protocol::makeError(ErrorCode::Cancelled,
                                 "cancelled: the client's reply queue was full");
    case StopReason::OutputFailed:
      return protocol::makeError(ErrorCode::Internal, "encoding the reply failed");
    case StopReason::None:
      break;
  }
  return protocol::makeError(ErrorCode::Internal, "stopError: the request was not stopped");
}

double jobCost(const protocol::Request& request) {
  if (const auto* render = std::get_if<protocol::RenderRequest>(&request)) {
    const double pixels = static_cast<double>(render->width) * render->height * render->rail.views;
    return 1.0 + pixels / 1e5;
  }
  return 1.0;
}

bool isSmallJob(const protocol::Request& request) {
  if (std::holds_alternative<protocol::ListScenesRequest>(request)) return true;
  const auto* render = std::get_if<protocol::RenderRequest>(&request);
  if (!render) return false;
  const std::uint64_t pixels = static_cast<std::uint64_t>(render->width) * render->height *
                               static_cast<std::uint64_t>(render->rail.views);
  return pixels <= kSmallRenderPixels;
}

RequestQueue::PushResult RequestQueue::push(Job& job) {
  {
    std::lock_guard lock(mutex_);
    if (closed_) return PushResult::Closed;
    // Ids must stay unique while in flight, or a cancel could not say which request it means.
    if (inFlight_.count({job.peer, job.id}) != 0) return PushResult::IdInUse;
    if (queued_ >= capacity_) return PushResult::Full;
    inFlight_.emplace(job.peer, job.id);
    Queued entry;
    entry.seq = nextSeq_++;
    const auto last = lastFinish_.find(job.peer);
    entry.start = std::max(virtualTime_, last == lastFinish_.end() ? 0.0 : last->second);
    entry.finish = entry.start + jobCost(job.request);
    entry.barrier = std::holds_alternative<protocol::LoadSceneRequest>(job.request) ||
                    std::holds_alternative<protocol::UnloadSceneRequest>(job.request);
    lastFinish_[job.peer] = entry.finish;
    const std::string peer = job.peer;
    entry.job = std::move(job);
    jobs_[peer].push_back(std::move(entry));
    ++queued_;
  }
  ready_.notify_all();  // either lane may be the one that can take it
  return PushResult::Queued;
}

template <class F>
void RequestQueue::forEachQueued(F&& f) const {
  for (const auto& [peer, queue] : jobs_)
    for (const Queued& entry : queue) f(entry);
}

Lane RequestQueue::laneOf(const PopOptions& options, const Job& job) const {
  return options.laneOf ? options.laneOf(job) : Lane::Main;
}

std::optional<std::string> RequestQueue::nextPeer(const PopOptions& options) const {
  // A running load or unload changes what every later job sees: nothing starts beside it.
  for (const Running& running : running_)
    if (running.barrier) return std::nullopt;
  std::set<std::string> paused, busy;
  for (const Running& running : running_) busy.insert(running.peer);  // its order
  if (options.paused) {
    for (const auto& [peer, queue] : jobs_)
      if (options.paused(peer)) paused.insert(peer);
  }
  // The earliest queued load or unload: only jobs that arrived before it may run (or itself,
  // when it is the earliest of all and nothing runs). Paused connections' jobs do not hold it
  // up (a render whose scene goes meanwhile ends NOT_FOUND, as any that waits while its scene
  // is unloaded).
  std::uint64_t barrier = UINT64_MAX, earliest = UINT64_MAX;
  for (const auto& [peer, queue] : jobs_) {
    if (paused.contains(peer)) continue;
    for (const Queued& entry : queue) {
      earliest = std::min(earliest, entry.seq);
      if (entry.barrier) barrier = std::min(barrier, entry.seq);
    }
  }
  const std::string* best = nullptr;
  const Queued* bestEntry = nullptr;
  for (const auto& [peer, queue] : jobs_) {
    if (paused.contains(peer) || busy.contains(peer)) continue;
    const Queued& head = queue.front();  // a connection's own jobs run in its order
    const bool eligible = head.seq < barrier ||
                          (head.seq == barrier && barrier == earliest && running_.empty());
    if (!eligible) continue;
    if (laneOf(options, head.job) != options.lane) continue;
    if (!bestEntry || head.finish < bestEntry->finish ||
        (head.finish == bestEntry->finish && head.seq < bestEntry->seq)) {
      best = &peer;
      bestEntry = &head;
    }
  }
  if (!best) return std::nullopt;
  return *best;
}

void RequestQueue::eraseIfEmpty(std::map<std::string, std::deque<Queued>>::iterator it) {
  if (it->second.empty()) jobs_.erase(it);
}

std::optional<Job> RequestQueue::pop(const PopOptions& options) {
  std::unique_lock lock(mutex_);
  const auto deadline = options.maxWait ? std::chrono::steady_clock::now() + *options.maxWait
                                        : std::chrono::steady_clock::time_point::max();
  std::optional<std::string> peer;
  while (true) {
    if (closed_) return std::nullopt;  // close() took the queued jobs
    if (queued_ > 0) {
      peer = nextPeer(options);
      if (peer) break;
      // A client that reads, or a lane that frees a connection, is not always announced here,
      // hence the bounded wait.
      ready_.wait_for(lock, std::chrono::milliseconds(20));
    } else if (options.maxWait) {
      ready_.wait_until(lock, deadline);
    } else {
      ready_.wait(lock);
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
  }
  const auto it = jobs_.find(*peer);
  Queued entry = std::move(it->second.front());
  it->second.pop_front();
  eraseIfEmpty(it);
  --queued_;
  virtualTime_ = std::max(virtualTime_, entry.start);
  // A connection whose last finish time virtual time has passed has no credit left to track.
  std::erase_if(lastFinish_, [&](const auto& item) { return item.second <= virtualTime_; });
  Job job = std::move(entry.job);
  const auto* load = std::get_if<protocol::LoadSceneRequest>(&job.request);
  running_.push_back(Running{job.peer, job.id, job.stop, load ? load->name : std::string(),
                             options.lane, entry.barrier});
  return job;
}

bool RequestQueue::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

bool RequestQueue::idInFlight(const std::string& peer, const std::string& id) const {
  std::lock_guard lock(mutex_);
  return inFlight_.count({peer, id}) != 0;
}

void RequestQueue::releaseId(const std::string& peer, const std::string& id) {
  std::lock_guard lock(mutex_);
  inFlight_.erase({peer, id});
}

void RequestQueue::finishRunning(Lane lane) {
  std::lock_guard lock(mutex_);
  for (Running& running : running_)
    if (running.lane == lane) running.finished = true;
}

void RequestQueue::handedOn(Lane lane) {
  {
    std::lock_guard lock(mutex_);
    std::erase_if(running_, [&](const Running& running) { return running.lane == lane; });
    // Idle: there is nobody to be fair to, so nobody keeps a debt into the next busy period.
    if (queued_ == 0 && running_.empty()) lastFinish_.clear();
  }
  // The connection's next job, or a load waiting for both lanes to be idle, may start now.
  ready_.notify_all();
}

RequestQueue::CancelResult RequestQueue::cancel(const std::string& peer,
                                                const std::string& target) {
  std::lock_guard lock(mutex_);
  for (const Running& running : running_) {
    if (running.finished || running.peer != peer || running.id != target) continue;
    // A job already stopping for another reason keeps that reason.
    StopReason none = StopReason::None;
    running.stop->compare_exchange_strong(none, StopReason::Cancelled);
    return {CancelOutcome::Flagged, std::nullopt};
  }
  const auto queue = jobs_.find(peer);
  if (queue == jobs_.end()) return {};
  const auto it = std::find_if(queue->second.begin(), queue->second.end(),
                               [&](const Queued& entry) { return entry.job.id == target; });
  if (it == queue->second.end()) return {};
  CancelResult result{CancelOutcome::Dequeued, std::move(it->job)};
  queue->second.erase(it);
  eraseIfEmpty(queue);
  --queued_;
  inFlight_.erase({peer, target});
  return result;
}

std::vector<Job> RequestQueue::dropPeer(const std::string& peer) {
  std::lock_guard lock(mutex_);
  for (const Running& running : running_)
    if (running.peer == peer) running.stop->store(StopReason::ClientGone);
  std::vector<Job> dropped;
  lastFinish_.erase(peer);
  const auto queue = jobs_.find(peer);
  if (queue == jobs_.end()) return dropped;
  for (Queued& entry : queue->second) {
    inFlight_.erase({peer, entry.job.id});
    dropped.push_back(std::move(entry.job));
  }
  queued_ -= queue->second.size();
  jobs_.erase(queue);
  return dropped;
}

std::vector<Job> RequestQueue::close() {
  std::vector<Job> queued;
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    for (const Running& running : running_) running.stop->store(StopReason::ShuttingDown);
    // Answered in arrival order.
    std::vector<Queued*> all;
    for (auto& [peer, queue] : jobs_)
      for (Queued& entry : queue) all.push_back(&entry);
    std::sort(all.begin(), all.end(), [](const Queued* a, const Queued* b) { return a->seq < b->seq; });
    for (Queued* entry : all) {
      inFlight_.erase({entry->job.peer, entry->job.id});
      queued.push_back(std::move(entry->job));
    }
    jobs_.clear();
    queued_ = 0;
  }
  ready_.notify_all();
  return queued;
}

bool RequestQueue::loadPending(const std::string& scene) const {
  std::lock_guard lock(mutex_);
  for (const Running& running : running_)
    if (!scene.empty() && running.loading == scene) return true;
  bool pending = false;
  forEachQueued([&](const Queued& entry) {
    const auto* load = std::get_if<protocol::LoadSceneRequest>(&entry.job.request);
    pending = pending || (load && load->name == scene);
  });
  return pending;
}

std::set<std::string> RequestQueue::scenesNeeded() const {
  std::lock_guard lock(mutex_);
  std::set<std::string> scenes;
  forEachQueued([&](const Queued& entry) {
    if (const auto* render = std::get_if<protocol::RenderRequest>(&entry.job.request)) {
      scenes.insert(render->scene);
    }
  });
  return scenes;
}

std::size_t RequestQueue::depth() const {
  std::lock_guard lock(mutex_);
  return queued_;
}

std::size_t RequestQueue::running() const {
  std::lock_guard lock(mutex_);
  return std::count_if(running_.begin(), running_.end(),
                       [](const Running& running) { return !running.finished; });
}

}  // namespace epivol::server
