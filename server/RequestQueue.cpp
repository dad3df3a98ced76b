#include "RequestQueue.h"

#include <algorithm>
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

RequestQueue::PushResult RequestQueue::push(Job& job) {
  {
    std::lock_guard lock(mutex_);
    if (closed_) return PushResult::Closed;
    // Ids must stay unique while in flight, or a cancel could not say which request it means.
    if (inFlight_.count({job.peer, job.id}) != 0) return PushResult::IdInUse;
    if (jobs_.size() >= capacity_) return PushResult::Full;
    inFlight_.emplace(job.peer, job.id);
    jobs_.push_back(std::move(job));
  }
  ready_.notify_one();
  return PushResult::Queued;
}

std::optional<Job> RequestQueue::pop() {
  std::unique_lock lock(mutex_);
  ready_.wait(lock, [&] { return closed_ || !jobs_.empty(); });
  if (closed_) return std::nullopt;  // close() took the queued jobs
  Job job = std::move(jobs_.front());
  jobs_.pop_front();
  const auto* load = std::get_if<protocol::LoadSceneRequest>(&job.request);
  running_ = Running{job.peer, job.id, job.stop, load ? load->name : std::string()};
  return job;
}

bool RequestQueue::idInFlight(const std::string& peer, const std::string& id) const {
  std::lock_guard lock(mutex_);
  return inFlight_.count({peer, id}) != 0;
}

void RequestQueue::releaseId(const std::string& peer, const std::string& id) {
  std::lock_guard lock(mutex_);
  inFlight_.erase({peer, id});
}

void RequestQueue::finishRunning() {
  std::lock_guard lock(mutex_);
  running_.reset();
}

RequestQueue::CancelResult RequestQueue::cancel(const std::string& peer,
                                                const std::string& target) {
  std::lock_guard lock(mutex_);
  if (running_ && running_->peer == peer && running_->id == target) {
    // A job already stopping for another reason keeps that reason.
    StopReason none = StopReason::None;
    running_->stop->compare_exchange_strong(none, StopReason::Cancelled);
    return {CancelOutcome::Flagged, std::nullopt};
  }
  const auto it = std::find_if(jobs_.begin(), jobs_.end(), [&](const Job& job) {
    return job.peer == peer && job.id == target;
  });
  if (it == jobs_.end()) return {};
  CancelResult result{CancelOutcome::Dequeued, std::move(*it)};
  jobs_.erase(it);
  inFlight_.erase({peer, target});
  return result;
}

std::vector<Job> RequestQueue::dropPeer(const std::string& peer) {
  std::lock_guard lock(mutex_);
  if (running_ && running_->peer == peer) running_->stop->store(StopReason::ClientGone);
  std::vector<Job> dropped;
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    if (it->peer == peer) {
      inFlight_.erase({it->peer, it->id});
      dropped.push_back(std::move(*it));
      it = jobs_.erase(it);
    } else {
      ++it;
    }
  }
  return dropped;
}

std::vector<Job> RequestQueue::close() {
  std::vector<Job> queued;
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    if (running_) running_->stop->store(StopReason::ShuttingDown);
    for (const Job& job : jobs_) inFlight_.erase({job.peer, job.id});
    queued.assign(std::make_move_iterator(jobs_.begin()), std::make_move_iterator(jobs_.end()));
    jobs_.clear();
  }
  ready_.notify_all();
  return queued;
}

bool RequestQueue::loadPending(const std::string& scene) const {
  std::lock_guard lock(mutex_);
  if (running_ && !scene.empty() && running_->loading == scene) return true;
  return std::any_of(jobs_.begin(), jobs_.end(), [&](const Job& job) {
    const auto* load = std::get_if<protocol::LoadSceneRequest>(&job.request);
    return load && load->name == scene;
  });
}

std::set<std::string> RequestQueue::scenesNeeded() const {
  std::lock_guard lock(mutex_);
  std::set<std::string> scenes;
  for (const Job& job : jobs_) {
    if (const auto* render = std::get_if<protocol::RenderRequest>(&job.request)) {
      scenes.insert(render->scene);
    }
  }
  return scenes;
}

std::size_t RequestQueue::depth() const {
  std::lock_guard lock(mutex_);
  return jobs_.size();
}

std::size_t RequestQueue::running() const {
  std::lock_guard lock(mutex_);
  return running_ ? 1 : 0;
}

}  // namespace epivol::server
