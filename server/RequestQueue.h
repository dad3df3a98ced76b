#pragma once
// The bounded queue between the I/O thread (which decodes requests) and the render thread
// (which runs them, one at a time), and the bookkeeping both need about work in flight: which
// request is running, which ids a connection has in flight, how to stop a request.
//
// Scheduling is fair between connections, not first come first served: each connection's jobs
// run in its own arrival order, and between connections the render thread takes the job with
// the smallest virtual finish time (weighted fair queuing, the job's cost estimated from its
// output pixels). That approximates sharing the render thread equally between the connections
// with work queued: a small render does not wait for the large streams other clients queued
// before it (before, FIFO: 7.9-8.4 s behind three 48-view 420x560 streams), and a large one
// still runs once its turn comes (virtual time only grows, so nothing starves). load_scene and
// unload_scene change what later renders see, so they stay in arrival order across connections:
// each waits for every job queued before it, and jobs queued after it wait for it.
//
// Two render threads take jobs from it (RenderWorker): the main one, and a lane for small jobs
// (a render of few output pixels, list_scenes) with its own GL context, so a small render runs
// while the main thread is inside another client's large frame, which cannot be interrupted.
// Each job has one lane (the caller's LaneOf says which), a connection has at most one job
// running in either, and a load or unload runs alone: it starts only when both are idle, and
// nothing starts while it runs.
//
// A connection whose client leaves much of its reply window unread is paused: its next job
// stays queued (other connections' jobs run meanwhile) until the client reads, rather than
// rendering a frame whose slices could only overflow the window.
//
// Ownership of a job's final reply follows the job: while queued, whoever takes it out of the
// queue (cancel, a vanished client, shutdown) answers it; once popped, the render thread does.
// So each request gets exactly one final reply however it ends.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "Lane.h"
#include "epivol/protocol/Codec.h"

namespace epivol::server {

// Why a running job should stop. The I/O thread sets it; the render thread checks it between
// views and messages (a frame that is being rendered is never interrupted).
enum class StopReason {
  None,
  Cancelled,
  ClientGone,
  ShuttingDown,
  ReplyQueueFull,  // the client's window overflowed; the OutputStage writes its final reply
  OutputFailed,    // encoding failed; the OutputStage writes its final reply
};
using StopFlag = std::atomic<StopReason>;

// The final reply of a request ended for `reason` (not None), the same whichever thread ends it.
protocol::ErrorInfo stopError(StopReason reason);

struct Job {
  std::string peer;           // the ROUTER identity of the connection that sent it
  std::string id;             // the request id, unique among the connection's requests in flight
  protocol::Request request;  // load_scene, unload_scene, list_scenes or render
  protocol::Payload payload;
  std::chrono::steady_clock::time_point received;
  std::shared_ptr<StopFlag> stop = std::make_shared<StopFlag>(StopReason::None);
};

// What a job costs the render thread, in units of about 100k output pixels (a 48-view 420x560
// render is 114, a 4-view 32x24 one 1); loads, unloads and lists count 1. Only the ratio
// between jobs matters to the scheduler.
double jobCost(const protocol::Request& request);

// Frame pixels (width x height x views) up to which a render is small: 8 views of 420 x 560
// (1.9 M), 4 of 512 x 512; the 48-view 420x560 stream of a display has 5.4 times as many.
// Refocus and the output (slices, quilt, native) do not count, so a render that only reads the
// last frame again takes the lane that rendered it.
inline constexpr std::uint64_t kSmallRenderPixels = std::uint64_t{1} << 21;
// Whether a request may take the small lane: list_scenes, or a render of at most
// kSmallRenderPixels.
bool isSmallJob(const protocol::Request& request);

class RequestQueue {
 public:
  explicit RequestQueue(std::size_t capacity) : capacity_(capacity) {}

  enum class PushResult { Queued, Full, Closed, IdInUse };
  // The job is moved from only when Queued.
  PushResult push(Job& job);

  // Whether a connection's next job must wait: its client has not read what it was sent.
  using Paused = std::function<bool(const std::string& peer)>;
  // The lane a job runs on; asked under the queue's lock, the same function for both lanes.
  // Without one every job is Main.
  using LaneOf = std::function<Lane(const Job& job)>;
  struct PopOptions {
    Lane lane = Lane::Main;
    Paused paused;
    LaneOf laneOf;
    // Returns nothing after this long without a job (the small lane tidies up then).
    std::optional<std::chrono::milliseconds> maxWait;
  };
  // Blocks until a job of `lane` may run (it becomes that lane's running job), close() was
  // called, or maxWait passed; takes the job the fair schedule (see the top of this file) says
  // is next, skipping connections that `paused` names (asked again every 20 ms while only those
  // have jobs queued) and connections with a job running.
  std::optional<Job> pop(const PopOptions& options);
  std::optional<Job> pop() { return pop(PopOptions{}); }
  bool closed() const;
  // Whether the connection has a request with this id in flight: queued, running, or finished
  // but with its final reply not yet handed on (releaseId).
  bool idInFlight(const std::string& peer, const std::string& id) const;
  // The final reply of a job that was popped is on its way: the id may be used again.
  void releaseId(const std::string& peer, const std::string& id);

  // That lane's render thread is done with its running job (called before its final reply is
  // sent, so a client that reads the reply and asks for stats sees the job gone).
  void finishRunning(Lane lane = Lane::Main);
  // ... and has handed its final reply to the encoder: the connection's next job may start
  // (on either lane; before this, a small job could overtake its connection's final reply).
  void handedOn(Lane lane = Lane::Main);

  enum class CancelOutcome { NotFound, Dequeued, Flagged };
  struct CancelResult {
    CancelOutcome outcome = CancelOutcome::NotFound;
    std::optional<Job> dequeued;  // set when Dequeued: the caller answers it CANCELLED
  };
  CancelResult cancel(const std::string& peer, const std::string& target);

  // The connection is gone: its queued jobs are returned (nobody to answer, but they are logged)
  // and its running job, if any, is flagged ClientGone.
  std::vector<Job> dropPeer(const std::string& peer);

  // Refuses further pushes, flags the running job ShuttingDown and returns the queued jobs for
  // the caller to answer SHUTTING_DOWN. pop() returns nothing from now on.
  std::vector<Job> close();

  // Whether a load_scene of `scene` is queued or running: a render naming it is accepted
  // because it runs after the load. The running load adds its scene to the registry before
  // finishRunning(), so checking this first and the registry second never misses a scene.
  bool loadPending(const std::string& scene) const;
  // Scenes that queued renders name; the registry never evicts these to make room.
  std::set<std::string> scenesNeeded() const;

  std::size_t depth() const;
  std::size_t running() const;  // 0, 1 or 2 (one per lane)

 private:
  struct Running {
    std::string peer, id;
    std::shared_ptr<StopFlag> stop;
    std::string loading;  // the scene a running load_scene creates, else empty
    Lane lane = Lane::Main;
    bool barrier = false;  // a load or unload: nothing else starts while it runs
    bool finished = false;  // finishRunning: no longer counted as active, still until handedOn
  };

  struct Queued {
    Job job;
    std::uint64_t seq = 0;  // arrival order over all connections
    double finish = 0;      // virtual finish time: start + cost
    double start = 0;       // virtual start time: max(now, the connection's previous finish)
    bool barrier = false;   // load_scene or unload_scene: runs in arrival order
  };
  // Calls f(Queued&) for every queued job.
  template <class F>
  void forEachQueued(F&& f) const;
  // The peer whose head job runs next, or nothing when none may run.
  std::optional<std::string> nextPeer(const PopOptions& options) const;
  Lane laneOf(const PopOptions& options, const Job& job) const;
  void eraseIfEmpty(std::map<std::string, std::deque<Queued>>::iterator it);

  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::map<std::string, std::deque<Queued>> jobs_;  // queued jobs per connection, in its order
  std::map<std::string, double> lastFinish_;  // per connection with jobs queued
  double virtualTime_ = 0;  // start time of the job that ran last
  std::uint64_t nextSeq_ = 0;
  std::size_t queued_ = 0;
  std::vector<Running> running_;  // at most one per lane
  std::set<std::pair<std::string, std::string>> inFlight_;  // (peer, id) of every job pushed
  std::size_t capacity_;
  bool closed_ = false;
};

}  // namespace epivol::server
