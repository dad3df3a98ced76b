// Delivery under slow, stuck, late and greedy clients: the render thread never waits for a
// client, a client that reads late still gets exactly one final reply, duplicate ids are refused
// without an id, and many small requests in flight keep their throughput.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <map>

#include "DaemonFixture.h"

namespace epivol::e2e {
namespace {

// A DEALER that takes (almost) nothing from the network until told to: its libzmq queue holds
// one message and its kernel buffer 4 KiB, as a packer busy with the previous frame would.
class StuckClient {
 public:
  explicit StuckClient(const std::string& endpoint) : socket_(context(), zmq::socket_type::dealer) {
    socket_.set(zmq::sockopt::linger, 0);
    socket_.set(zmq::sockopt::rcvhwm, 1);
    socket_.set(zmq::sockopt::rcvbuf, 4096);
    socket_.connect(endpoint);
  }
  void send(const std::string& id, const protocol::Request& request) {
    const protocol::Frames frames = protocol::encodeRequest(id, request);
    for (std::size_t i = 0; i < frames.size(); ++i)
      socket_.send(zmq::buffer(frames[i]),
                   i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
  std::optional<protocol::DecodedReply> receive(std::chrono::milliseconds timeout) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, timeout) == 0) return std::nullopt;
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(socket_, std::back_inserter(parts))) return std::nullopt;
    protocol::Frames frames;
    for (const auto& part : parts)
      frames.emplace_back(part.data<std::uint8_t>(), part.data<std::uint8_t>() + part.size());
    return protocol::decodeReply(frames);
  }

 private:
  zmq::socket_t socket_;
};

// What a late reader got for one render: progress messages, then the final reply.
struct LateRead {
  int accepted = 0, slices = 0, afterFinal = 0;
  std::optional<protocol::DecodedReply> final;
};

LateRead readAll(StuckClient& client, const std::string& id) {
  LateRead read;
  while (!read.final) {
    std::optional<protocol::DecodedReply> reply = client.receive(kReplyTimeout);
    if (!reply) throw std::runtime_error("the late reader got no final reply");
    if (!reply->ok()) throw std::runtime_error("undecodable reply: " + reply->error.message);
    if (reply->id != id) throw std::runtime_error("a reply for id " + reply->id.value_or("null"));
    if (std::holds_alternative<protocol::AcceptedReply>(*reply->message)) ++read.accepted;
    if (std::holds_alternative<protocol::SliceReply>(*reply->message)) ++read.slices;
    if (protocol::isFinal(*reply->message)) read.final = std::move(*reply);
  }
  while (client.receive(200ms)) ++read.afterFinal;
  return read;
}

// 128 raw 256 x 256 slices are 32 MiB: far more than ZeroMQ's 32-message queue, the TCP
// buffers and a 1 MiB window together hold (34 slices got out when measured), so a client that
// does not read overflows. (Over ipc:// the kernel buffers took all 32 MiB, hence tcp.)
protocol::RenderRequest bigStream() {
  protocol::RenderRequest request = tinyRender("cube", 128);
  request.width = 256;
  request.height = 256;
  return request;
}

// Before: the render thread waited for each stuck client until heartbeats dropped it (about
// 10 s each; three delayed another client's render by 30.6 s) and their final replies were
// lost. Now each stuck render ends as soon as its window is full, the other client is served,
// and each stuck client, once it reads, finds its accepted, the slices that fit, and one final
// CANCELLED saying why.
TEST(Delivery, StuckReadersDelayNobodyAndReadTheirFinalReplyLate) {
  Daemon daemon{{.args = {"--client-window", "1MiB"}, .tcp = true}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  std::vector<std::unique_ptr<StuckClient>> stuck;
  for (int i = 0; i < 3; ++i) {
    stuck.push_back(std::make_unique<StuckClient>(daemon.endpoint()));
    stuck.back()->send("big", bigStream());
  }
  const auto start = Clock::now();
  client.send("small", tinyRender("cube", 4));
  const RenderResult result = collectRender(client, "small", 30s);
  const auto waited = Clock::now() - start;
  ASSERT_EQ(result.error(), nullptr) << result.error()->message;
  EXPECT_EQ(result.slices.size(), 4u);
  // Three 128-view frames of the cube take well under a second each on llvmpipe; waiting for
  // the stuck clients took 10 s each.
  EXPECT_LT(waited, 8s) << std::chrono::duration<double>(waited).count() << " s";

  // Which stuck client overflows depends on how much ZeroMQ and the kernel buffered before the
  // window filled (34 slices when measured alone; under a loaded machine's timing a stream was
  // seen to go through whole). Each must end with exactly one final reply that says what it got:
  // done after all 128, or CANCELLED naming the queue and the count; at least one overflows.
  int overflowed = 0;
  for (auto& late : stuck) {
    const LateRead read = readAll(*late, "big");
    EXPECT_EQ(read.accepted, 1);
    EXPECT_LE(read.slices, 128);
    EXPECT_EQ(read.afterFinal, 0);
    ASSERT_TRUE(read.final);
    if (read.slices == 128 && std::holds_alternative<protocol::DoneReply>(*read.final->message)) continue;
    ++overflowed;
    EXPECT_LT(read.slices, 128);
    const auto* error = std::get_if<protocol::ErrorReply>(&*read.final->message);
    ASSERT_NE(error, nullptr) << protocol::messageType(*read.final->message);
    EXPECT_EQ(error->error.code, ErrorCode::Cancelled);
    EXPECT_NE(error->error.message.find("reply queue was full"), std::string::npos)
        << error->error.message;
    EXPECT_NE(error->error.message.find(std::to_string(read.slices) + " of 128"),
              std::string::npos)
        << error->error.message;
  }
  EXPECT_GE(overflowed, 1);
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("alive", protocol::PingRequest{})));
}

// The stream: 48 views of 420 x 560 as PNG slices, the atrium through `dual` (the main
// job's render, about 0.6 s per frame here on llvmpipe alone, plus 48 readbacks and PNG
// encodes). Streams of different `variant`s differ in the field of view, so each renders its
// frame: the same stream again only reads the kept frame back (server/README.md, "The last
// frame").
protocol::RenderRequest displayStream(int variant = 0) {
  protocol::RenderRequest request = tinyRender("atrium", 48, protocol::OutputKind::Slices,
                                               protocol::ImageFormat::Png);
  request.pipeline = protocol::Pipeline::Dual;
  request.width = 420;
  request.height = 560;
  request.rail.fovDeg = 40 + 0.5 * variant;
  return request;
}

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

// Wall time of one small render (4 views, 32 x 24 unless told) from send to `done`. Each
// `variant` is another field of view, so it renders rather than reading the last frame again.
double smallRenderSeconds(Client& client, const std::string& id, int variant = 0, int width = 32,
                          int height = 24) {
  protocol::RenderRequest request = tinyRender("atrium", 4);
  request.width = width;
  request.height = height;
  request.rail.fovDeg = 30 + 0.25 * variant;
  const auto start = Clock::now();
  client.send(id, request);
  const RenderResult result = collectRender(client, id, 60s);
  if (result.error()) throw std::runtime_error(id + ": " + result.error()->message);
  if (result.slices.size() != 4) throw std::runtime_error(id + ": not 4 slices");
  const auto* done = std::get_if<protocol::DoneReply>(&*result.final.message);
  if (!done || done->stagesMs.size() < 2) throw std::runtime_error(id + ": not rendered");
  return seconds(Clock::now() - start);
}

double medianPingSeconds(Client& client, const std::string& prefix, int count) {
  std::vector<double> times;
  for (int i = 0; i < count; ++i) {
    const auto start = Clock::now();
    as<protocol::PongReply>(client.call(prefix + std::to_string(i), protocol::PingRequest{}));
    times.push_back(seconds(Clock::now() - start));
  }
  return median(times);
}

// The target: while one, and while three, clients never read a 48-view 420x560 slice
// stream, another client's small render completes within 1 s of when it would alone, and its
// ping within 50 ms (median).
//
// Before (one FIFO for the render thread and the encoder) the small render waited for every
// stream's frame and PNGs: 7.9-8.4 s behind three. Fair queuing between connections (2026-12-16)
// left it waiting for the stream the render thread was in, frame and readback, which cannot be
// interrupted: 3.3-4.6 s behind one, 4.0-6.4 s behind three on this loaded 2-core llvmpipe box.
// Now small renders have a render thread and GL context of their own (RenderWorker's small
// lane), so the bound is the target itself: every one of three small renders sent while the
// streams are queued or running ends within 1 s of the small render's median alone. That the
// main thread was still busy with a stream when the first of them ended is checked too, so the
// bound cannot pass because the streams were over.
// `width` x `height`: the small render's view size (4 views).
void expectSmallRenderUnharmedBy(int stuckCount, int width, int height) {
  // EPIVOL_E2E_SCHEDULE_LOG=1 prints the daemon's debug log (what the render threads ran, when).
  const bool showLog = std::getenv("EPIVOL_E2E_SCHEDULE_LOG") != nullptr;
  Daemon daemon{{.logLevel = showLog ? "debug" : "warn", .tcp = true}};
  Client client(daemon.endpoint());
  Client pinger(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("atrium", "atrium", 1)));
  double holdS = 0;
  int variant = 0;
  for (const std::string id : {"warm-stream", "stream-alone"}) {  // the first compiles programs
    client.send(id, displayStream(variant++));
    const RenderResult alone = collectRender(client, id, 120s);
    ASSERT_EQ(alone.error(), nullptr) << alone.error()->message;
    holdS = as<protocol::DoneReply>(alone.final).frameMs / 1e3;
  }
  std::vector<double> alone;
  int smallVariant = 0;
  for (int i = 0; i < 3; ++i)
    alone.push_back(
        smallRenderSeconds(client, "alone" + std::to_string(i), smallVariant++, width, height));
  const double aloneS = median(alone);
  const double pingAlone = medianPingSeconds(pinger, "ping-alone", 21);

  std::vector<std::unique_ptr<StuckClient>> stuck;
  for (int i = 0; i < stuckCount; ++i) {
    stuck.push_back(std::make_unique<StuckClient>(daemon.endpoint()));
    stuck.back()->send("stream", displayStream(variant++));
  }
  // Until the streams are queued (or running): the small render comes after all of them.
  waitForStats(pinger, [&](const protocol::StatsReply& s) {
    return s.queueDepth + s.active >= static_cast<std::uint64_t>(stuckCount);
  });
  std::vector<double> behind;
  std::uint64_t streamsLeft = 0;
  for (int i = 0; i < 3; ++i) {
    behind.push_back(
        smallRenderSeconds(client, "behind" + std::to_string(i), smallVariant++, width, height));
    if (i == 0) {
      const auto s = as<protocol::StatsReply>(pinger.call("busy", protocol::StatsRequest{}));
      streamsLeft = s.queueDepth + s.active;
    }
  }
  // While the streams still render or encode.
  const double pingBehind = medianPingSeconds(pinger, "ping-behind", 21);
  // The stuck clients were never harmed either: each finds its whole stream once it reads. Its
  // `done` says how long it held the main render thread under this load (frame, readback, and
  // for the later ones waits for the encoder).
  double hold = 1e9;
  std::string holds;  // per stream: its hold, of which readback (the `output` stage)
  for (auto& late : stuck) {
    const LateRead read = readAll(*late, "stream");
    EXPECT_EQ(read.slices, 48);
    ASSERT_TRUE(read.final);
    const protocol::DoneReply& done = as<protocol::DoneReply>(*read.final);
    hold = std::min(hold, done.frameMs / 1e3);
    double output = 0;
    for (const auto& [stage, ms] : done.stagesMs)
      if (stage == "output") output = ms;
    holds += " " + std::to_string(done.frameMs / 1e3) + " s (readback " +
             std::to_string(output / 1e3) + " s)";
  }
  std::cout << stuckCount << " stuck, small render 4 x " << width << "x" << height
            << ": a stream alone holds the render thread " << holdS
            << " s, the stuck streams' shortest hold " << hold << " s; small render alone "
            << aloneS << " s, behind " << behind[0] << ", " << behind[1] << ", " << behind[2]
            << " s; ping median alone " << pingAlone * 1e3 << " ms, behind " << pingBehind * 1e3
            << " ms; streams queued or running after the first small render: " << streamsLeft
            << "; the stuck streams' holds:" << holds << "\n";
  if (showLog) std::cout << daemon.log();
  EXPECT_GE(streamsLeft, 1u) << "the streams were over before the small render: nothing measured";
  EXPECT_LT(*std::max_element(behind.begin(), behind.end()), aloneS + 1.0)
      << "alone " << aloneS << " s, behind " << behind[0] << ", " << behind[1] << ", "
      << behind[2] << " s";
  EXPECT_LT(pingBehind, pingAlone + 0.05) << "alone " << pingAlone << " s, behind " << pingBehind;
}

// EPIVOL_E2E_SMALL_SIZE=WxH measures a larger small render, e.g. 420x560 (docs/BENCHMARKS.md,
// 2026-12-16 (c)). Not a test of its own: such a render costs 0.4-1 s of the CPU alone, so
// whatever else runs on the machine (another test beside it under ctest -j2, other builds)
// stretches it by a multiple, and 1 s over alone measures the machine more than the daemon.
void expectSmallRenderUnharmedBy(int stuckCount) {
  int width = 32, height = 24;
  if (const char* size = std::getenv("EPIVOL_E2E_SMALL_SIZE"))
    std::sscanf(size, "%dx%d", &width, &height);
  expectSmallRenderUnharmedBy(stuckCount, width, height);
}

TEST(Delivery, SmallRenderBehindOneStuckStream) { expectSmallRenderUnharmedBy(1); }
TEST(Delivery, SmallRenderBehindThreeStuckStreams) { expectSmallRenderUnharmedBy(3); }

// Small renders have their own render thread (the small lane), but one connection's requests
// still run in the order it sent them: its small render waits for its own stream. Another
// connection's small render does not wait: it ends while the stream renders, and the first
// connection's small render is still queued then (it can only start once the stream is done).
TEST(Delivery, SmallRendersOvertakeOnlyOtherConnections) {
  Daemon daemon{{.tcp = true}};
  Client client(daemon.endpoint());
  Client other(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("atrium", "atrium", 1)));
  smallRenderSeconds(other, "warm");  // the small lane compiles its programs
  client.send("stream", displayStream());
  client.send("small", tinyRender("atrium", 4));
  waitForStats(other, [](const protocol::StatsReply& s) { return s.active >= 1; });
  smallRenderSeconds(other, "overtaking", 1);
  const auto after = as<protocol::StatsReply>(other.call("after", protocol::StatsRequest{}));
  EXPECT_EQ(after.queueDepth, 1u) << "the first connection's small render is not still waiting";
  const Finals finals = collectFinals(client, {"stream", "small"}, 120s);
  EXPECT_EQ(finals.order, (std::vector<std::string>{"stream", "small"}));
  ASSERT_EQ(finals.error("stream"), nullptr) << finals.error("stream")->message;
  ASSERT_EQ(finals.error("small"), nullptr) << finals.error("small")->message;
  EXPECT_EQ(finals.progress.at("stream"), 1 + 48);
  EXPECT_EQ(finals.progress.at("small"), 1 + 4);
}

// A connection with more than half its window unread gets nothing new started: its second
// stream stays queued (not rendered into certain overflow) while another client is served, and
// runs once the client reads. Without the pause the second stream started at once and was
// CANCELLED after one frame. The window holds 16 of the 256 KiB slices: with 4 (1 MiB) the
// kernel's socket buffers, which grow while the client does not read, once took the two slices
// that bring the unread part below half, and the second stream ran before the pause was seen.
TEST(Delivery, UnreadWindowPausesTheConnectionsNextRender) {
  Daemon daemon{{.args = {"--client-window", "4MiB"}, .tcp = true}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  StuckClient stuck(daemon.endpoint());
  stuck.send("first", bigStream());
  stuck.send("second", bigStream());
  const auto paused = [](const protocol::StatsReply& s) { return s.active == 0 && s.queueDepth == 1; };
  waitForStats(client, paused, 30s);
  std::this_thread::sleep_for(1s);
  EXPECT_TRUE(paused(as<protocol::StatsReply>(client.call("still", protocol::StatsRequest{}))));
  client.send("small", tinyRender("cube", 4));
  EXPECT_EQ(collectRender(client, "small", 30s).error(), nullptr);

  std::map<std::string, protocol::DecodedReply> finals;
  while (finals.size() < 2) {
    std::optional<protocol::DecodedReply> reply = stuck.receive(kReplyTimeout);
    ASSERT_TRUE(reply) << finals.size() << " final replies";
    ASSERT_TRUE(reply->ok()) << reply->error.message;
    const std::string id = reply->id.value_or("null");
    ASSERT_TRUE(id == "first" || id == "second") << id;
    ASSERT_FALSE(finals.contains(id)) << "a second final reply for " << id;
    if (protocol::isFinal(*reply->message)) finals.emplace(id, std::move(*reply));
  }
  const auto* first = std::get_if<protocol::ErrorReply>(&*finals.at("first").message);
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(first->error.code, ErrorCode::Cancelled) << first->error.message;
  // The second ran once the client read: done, or CANCELLED if this reader fell behind again.
  const protocol::Reply& second = *finals.at("second").message;
  const auto* error = std::get_if<protocol::ErrorReply>(&second);
  EXPECT_TRUE(std::holds_alternative<protocol::DoneReply>(second) ||
              (error && error->error.code == ErrorCode::Cancelled))
      << protocol::messageType(second);
}

// Before: ZMTP heartbeats (5 s timeout, 10 s TTL) dropped a live client whose libzmq stopped
// reading, and its replies with it. A stream that fits the buffers must arrive whole however
// late the client reads.
TEST(Delivery, LateReaderGetsEverything) {
  Daemon daemon{{.tcp = true}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  StuckClient late(daemon.endpoint());
  late.send("late", tinyRender("cube", 16));
  std::this_thread::sleep_for(7s);
  const LateRead read = readAll(late, "late");
  EXPECT_EQ(read.accepted, 1);
  EXPECT_EQ(read.slices, 16);
  ASSERT_TRUE(read.final);
  EXPECT_NO_THROW(as<protocol::DoneReply>(*read.final));
  EXPECT_EQ(read.afterFinal, 0);
}

// A client that reads, but slowly (one message per 30 ms, its socket buffers tiny), gets its
// whole stream, in order, when its unread replies fit its window, and another client's render
// queued behind it is done before the slow client has finished reading (it waits for the
// stream's frame, not for its reader).
TEST(Delivery, SlowReaderGetsEverythingAndDelaysNobody) {
  Daemon daemon{{.tcp = true}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  StuckClient slow(daemon.endpoint());
  protocol::RenderRequest stream = tinyRender("cube", 80);  // 80 x 940 KB raw slices
  stream.pipeline = protocol::Pipeline::Multiview;
  stream.width = 420;
  stream.height = 560;
  slow.send("stream", stream);
  std::this_thread::sleep_for(100ms);  // the stream is queued first
  const auto start = Clock::now();
  client.send("small", tinyRender("cube", 4));
  const RenderResult small = collectRender(client, "small", 30s);
  const auto waited = Clock::now() - start;
  ASSERT_EQ(small.error(), nullptr) << small.error()->message;
  int slices = 0;
  std::optional<protocol::DecodedReply> final;
  while (!final) {
    std::optional<protocol::DecodedReply> reply = slow.receive(kReplyTimeout);
    ASSERT_TRUE(reply) << "after " << slices << " slices";
    ASSERT_EQ(reply->id, "stream");
    if (const auto* slice = std::get_if<protocol::SliceReply>(&*reply->message)) {
      EXPECT_EQ(slice->view, slices);
      ++slices;
    }
    if (protocol::isFinal(*reply->message)) final = std::move(*reply);
    std::this_thread::sleep_for(30ms);
  }
  const auto slowTook = Clock::now() - start;
  EXPECT_EQ(slices, 80);
  EXPECT_NO_THROW(as<protocol::DoneReply>(*final));
  EXPECT_LT(waited, slowTook) << std::chrono::duration<double>(waited).count() << " s vs "
                              << std::chrono::duration<double>(slowTook).count() << " s";
}

double secondsFor2000Pings(Client& client, int inFlight, const std::string& prefix) {
  const auto start = Clock::now();
  int sent = 0, received = 0;
  while (received < 2000) {
    while (sent < 2000 && sent - received < inFlight)
      client.send(prefix + std::to_string(sent++), protocol::PingRequest{});
    as<protocol::PongReply>(client.receive(5s));
    ++received;
  }
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Before: 120 ms with 32 in flight, 5.7 s with 64 (the Outbox's retry backoff kept doubling
// while replies flowed).
TEST(Delivery, ManyPingsInFlightKeepTheirThroughput) {
  Daemon daemon;
  Client client(daemon.endpoint());
  const double t32 = secondsFor2000Pings(client, 32, "a");
  const double t64 = secondsFor2000Pings(client, 64, "b");
  const double t256 = secondsFor2000Pings(client, 256, "c");
  // 3x plus a margin for a loaded 2-core machine; the cliff was 48x.
  EXPECT_LT(t64, 3 * t32 + 0.2) << t32 << " s vs " << t64 << " s";
  EXPECT_LT(t256, 3 * t32 + 0.2) << t32 << " s vs " << t256 << " s";
}

// A client that sends and never reads is told BUSY past 1000 unread replies instead of growing
// the daemon's memory; it still gets a reply for every request once it reads.
TEST(Delivery, AFloodWithoutReadingIsAnsweredBusy) {
  Daemon daemon;
  StuckClient greedy(daemon.endpoint());
  for (int i = 0; i < 3000; ++i) greedy.send("p" + std::to_string(i), protocol::PingRequest{});
  std::this_thread::sleep_for(500ms);
  int pongs = 0, busy = 0;
  while (pongs + busy < 3000) {
    std::optional<protocol::DecodedReply> reply = greedy.receive(5s);
    ASSERT_TRUE(reply) << pongs << " pongs, " << busy << " busy";
    if (std::holds_alternative<protocol::PongReply>(*reply->message)) ++pongs;
    if (const auto* error = std::get_if<protocol::ErrorReply>(&*reply->message)) {
      EXPECT_EQ(error->error.code, ErrorCode::Busy) << error->error.message;
      ++busy;
    }
  }
  EXPECT_GT(busy, 0);
  EXPECT_GE(pongs, 1000);
}

}  // namespace
}  // namespace epivol::e2e
