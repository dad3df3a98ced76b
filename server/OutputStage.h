#pragma once
// Encoding and hand-off, off the GL thread. The render thread pushes every reply of the jobs it
// runs, in order: slices and quilts as float pixels, final replies already encoded. One encoder
// thread takes them in the same order, encodes (PNG/EXR/rgba8), and passes them to the I/O
// thread through a ReplyChannel. So the render thread only ever waits for the encoder (when the
// images waiting for it exceed its budget), never for a client.
//
// The encoder keeps each client's order but shares itself fairly between clients by pixels:
// it takes the next message of the client that has had the fewest pixels encoded since the
// encoder was last idle (a client that joins starts level with the least served one), so a
// small render's slices do not wait behind the PNGs of every stream queued before them (three
// 48-view 420x560 streams are about 150 encodes).
//
// Each client's replies that the I/O thread could not hand to ZeroMQ yet are counted in the
// SendWindow. The encoder never waits for a client: when a slice or quilt does not fit the
// client's window, that request is over. Its remaining slices are dropped, its render is
// stopped (StopReason::ReplyQueueFull), and its final reply becomes a CANCELLED error that says
// how much was sent and why; that error waits in the client's backlog like any reply, so a
// client that reads late still gets exactly one final reply.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>

#include "Lane.h"
#include "ReplyChannel.h"
#include "RequestQueue.h"
#include "SendWindow.h"
#include "epivol/Image.h"
#include "epivol/QuiltMetadata.h"
#include "epivol/protocol/Codec.h"

namespace zmq {
class context_t;
}

namespace epivol::server {

struct OutputItem {
  Lane lane = Lane::Main;  // the render thread that pushed it
  std::string peer, id;
  std::shared_ptr<StopFlag> stop;
  ReplyKind kind = ReplyKind::Progress;
  // A slice or quilt: its header and the pixels to encode into its payload.
  std::optional<protocol::Reply> header;
  std::optional<ImageF> image;
  protocol::ImageFormat format = protocol::ImageFormat::Png;
  std::optional<QuiltMetadata> quilt;  // a quilt: EXR header attributes
  int messages = 0;  // progress messages the request sends in all (for the overflow message)
  // A final reply: encoded, with what its log line needs.
  protocol::Frames frames;
  std::string type, detail;
  std::chrono::steady_clock::time_point received;
  std::optional<protocol::ErrorInfo> error;
};

class OutputStage {
 public:
  // budgetBytes: image bytes that may wait for the encoder before push() waits.
  OutputStage(zmq::context_t& context, SendWindow& window, RequestQueue& queue,
              std::uint64_t budgetBytes);
  // Sends what is queued, then WorkerStopped, and joins the thread.
  ~OutputStage();
  OutputStage(const OutputStage&) = delete;
  OutputStage& operator=(const OutputStage&) = delete;

  // Render threads. Waits while the images queued exceed the budget (unless the queue is empty)
  // and the item's job is not stopped. The small lane's images count in the budget too, but
  // it waits only while its own exceed a quarter of it: a small render's few slices never wait
  // for room that the main thread's stream has filled.
  void push(OutputItem item);
  // About the bytes a client's slices and quilts pushed here will take once encoded, for those
  // not through the encoder yet (RenderWorker adds them to the client's unread window when it
  // decides whether to start the client's next render: a fast frame is done before its slices
  // have reached the window).
  std::uint64_t waitingFor(const std::string& peer);

 private:
  void run();
  // Encodes a slice or quilt, or rewrites a final reply; false when nothing is to be sent.
  bool handle(OutputItem& item);
  std::uint64_t imageBytes(const OutputItem& item) const;
  static std::uint64_t wireBytes(const OutputItem& item);

  struct Overflow {
    int sent = 0;              // progress messages handed on before the window was full; -1:
                               // encoding failed (`failure` says why)
    std::uint64_t unread = 0;  // the client's bytes waiting when it was
    std::string failure;
  };

  zmq::context_t& context_;
  SendWindow& window_;
  RequestQueue& queue_;
  const std::uint64_t budget_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::map<std::string, std::deque<OutputItem>> items_;  // per client, in the render order
  std::map<std::string, double> served_;  // pixels encoded per client with items queued
  std::size_t count_ = 0;                 // items in all queues
  std::optional<OutputItem> stopped_;  // WorkerStopped: handed on after everything else
  std::uint64_t queuedBytes_ = 0;  // all lanes'
  std::uint64_t smallBytes_ = 0;   // the small lane's part
  std::map<std::string, std::uint64_t> waiting_;  // wireBytes per client, until encoded
  bool closing_ = false;
  // Encoder thread only.
  std::map<std::pair<std::string, std::string>, int> sent_;  // progress sent per running request
  std::map<std::pair<std::string, std::string>, Overflow> overflowed_;
  std::thread thread_;
};

}  // namespace epivol::server
