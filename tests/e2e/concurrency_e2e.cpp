// Several clients at once: all get complete results, a full queue answers BUSY at once, cancel
// ends queued and running work, and a client that dies mid-stream is cleaned up without
// disturbing the others.
#include <gtest/gtest.h>

#include <mutex>

#include "DaemonFixture.h"

namespace epivol::e2e {
namespace {

// Started with EPIVOL_E2E_DOOMED_CLIENT=<endpoint>, this executable is no test run: it plays a
// client that sends a long render, waits for its first slice and dies without closing anything,
// as a crashed client would. It runs from a static initializer, before GoogleTest's main, in a
// freshly exec'd process (forking the threaded test process instead would be fragile).
const bool kDoomedClientRan = [] {
  const char* endpoint = std::getenv("EPIVOL_E2E_DOOMED_CLIENT");
  if (!endpoint) return false;
  Client client(endpoint);
  protocol::RenderRequest request =
      tinyRender("cube", 256, protocol::OutputKind::Slices, protocol::ImageFormat::Png);
  request.width = 64;
  request.height = 48;
  client.send("doomed", request);
  while (true) {
    const protocol::DecodedReply reply = client.receive();
    if (std::holds_alternative<protocol::SliceReply>(*reply.message)) _exit(0);
    if (protocol::isFinal(*reply.message)) _exit(3);
  }
}();

TEST(Concurrency, SixteenClientsGetCompleteCorrectResults) {
  Daemon daemon{{.args = {"--max-queue", "64"}}};
  Client main(daemon.endpoint());
  as<protocol::SceneLoadedReply>(main.call("load", builtinLoad("cube", "cube")));
  const protocol::RenderRequest request = tinyRender("cube", 4);
  main.send("reference", request);
  const RenderResult reference = collectRender(main, "reference");
  ASSERT_EQ(reference.slices.size(), 4u);

  constexpr int kClients = 16, kRendersEach = 3;
  std::mutex mutex;
  std::vector<std::string> failures;
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      try {
        Client client(daemon.endpoint());
        for (int r = 0; r < kRendersEach; ++r) {
          const std::string id = "c" + std::to_string(c) + "-" + std::to_string(r);
          client.send(id, request);
          const RenderResult result = collectRender(client, id);
          if (result.error()) throw std::runtime_error(id + ": " + result.error()->message);
          if (result.slices.size() != 4) throw std::runtime_error(id + ": missing slices");
          for (std::size_t v = 0; v < 4; ++v) {
            // Same request, same scene, same GL state: the same pixels, byte for byte.
            if (result.slices[v].second != reference.slices[v].second) {
              throw std::runtime_error(id + ": view " + std::to_string(v) + " differs");
            }
          }
          as<protocol::DoneReply>(result.final);
        }
      } catch (const std::exception& e) {
        std::lock_guard lock(mutex);
        failures.push_back(e.what());
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (const std::string& failure : failures) ADD_FAILURE() << failure;
  const auto stats = as<protocol::StatsReply>(main.call("s", protocol::StatsRequest{}));
  EXPECT_EQ(stats.errors, 0u);
  EXPECT_EQ(stats.active, 0u);
}

TEST(Concurrency, FullQueueAnswersBusyAtOnce) {
  Daemon daemon{{.args = {"--max-queue", "1"}}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", slowScene()));
  const std::set<std::string> ids = {"s0", "s1", "s2", "s3"};
  for (const std::string& id : ids) client.send(id, slowRender(16));
  const Finals finals = collectFinals(client, ids);
  int busy = 0, done = 0;
  for (const std::string& id : finals.order) {
    if (const protocol::ErrorInfo* error = finals.error(id)) {
      EXPECT_EQ(error->code, ErrorCode::Busy) << error->message;
      EXPECT_TRUE(error->retryable);
      EXPECT_EQ(done, 0) << "BUSY came after a render finished, not at once";
      ++busy;
    } else {
      as<protocol::DoneReply>(finals.replies.at(id));
      ++done;
    }
  }
  // One request runs and one waits; which of the first two the render thread took before the
  // others arrived decides whether 2 or 3 are refused.
  EXPECT_GE(busy, 2);
  EXPECT_GE(done, 1);
  EXPECT_EQ(busy + done, 4);
}

TEST(Concurrency, CancelEndsQueuedAndRunningRenders) {
  Daemon daemon;
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", slowScene()));
  client.send("running", slowRender());
  client.send("queued", slowRender());
  as<protocol::AcceptedReply>(client.receive());
  as<protocol::AcceptedReply>(client.receive());

  client.send("cancel-queued", protocol::CancelRequest{"queued"});
  client.send("cancel-running", protocol::CancelRequest{"running"});
  const Finals finals =
      collectFinals(client, {"queued", "running", "cancel-queued", "cancel-running"});
  as<protocol::CancelledReply>(finals.replies.at("cancel-queued"));
  as<protocol::CancelledReply>(finals.replies.at("cancel-running"));
  ASSERT_NE(finals.error("queued"), nullptr);
  EXPECT_EQ(finals.error("queued")->code, ErrorCode::Cancelled);
  ASSERT_NE(finals.error("running"), nullptr);
  EXPECT_EQ(finals.error("running")->code, ErrorCode::Cancelled);
  // The cancel arrived while the frame rendered, so no slice went out.
  EXPECT_EQ(finals.progress.count("running"), 0u);

  // Both are finished now: a second cancel finds nothing.
  EXPECT_EQ(errorOf(client.call("again", protocol::CancelRequest{"running"})).code,
            ErrorCode::NotFound);
  const auto stats = waitForStats(client, [](const auto& s) { return s.active == 0; });
  EXPECT_EQ(stats.queueDepth, 0u);
}

TEST(Concurrency, ClientKilledMidStreamIsCleanedUp) {
  Daemon daemon{{.logLevel = "info"}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));

  Process doomed({"/proc/self/exe"}, daemon.dir() / "doomed.log",
                 {"EPIVOL_E2E_DOOMED_CLIENT=" + daemon.endpoint()});
  ASSERT_EQ(doomed.wait(30s), 0) << "the doomed client never saw a slice: "
                                 << readText(daemon.dir() / "doomed.log");

  // Another client is served while and after the dead one's render is cleaned up.
  client.send("other", tinyRender("cube", 4));
  const RenderResult other = collectRender(client, "other");
  EXPECT_EQ(other.error(), nullptr);
  EXPECT_EQ(other.slices.size(), 4u);

  const auto stats =
      waitForStats(client, [](const auto& s) { return s.active == 0 && s.queueDepth == 0; });
  EXPECT_EQ(stats.scenes, 1u);
  EXPECT_TRUE(daemon.logShows("CANCELLED: cancelled: the client disconnected")) << daemon.log();
  const std::string log = daemon.log();
  EXPECT_NE(log.find("is gone"), std::string::npos) << log;
  // 256 slices take far longer to stream than the disconnect takes to be noticed.
  EXPECT_NE(log.find("render id=\"doomed\""), std::string::npos) << log;
  EXPECT_NE(log.find("CANCELLED: cancelled: the client disconnected"), std::string::npos) << log;

  client.send("later", tinyRender("cube", 2));
  EXPECT_EQ(collectRender(client, "later").slices.size(), 2u);
}

}  // namespace
}  // namespace epivol::e2e
