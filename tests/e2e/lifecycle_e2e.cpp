// The daemon's life: startup checks on its flags, TCP on loopback, scenes evicted under the GPU
// budget, and SIGTERM: queued work answered SHUTTING_DOWN and exit 0 within --shutdown-timeout.
#include <gtest/gtest.h>

#include "DaemonFixture.h"
#include "epivol/Scene.h"

namespace epivol::e2e {
namespace {

CommandResult runDaemon(std::vector<std::string> args) {
  args.insert(args.begin(), (binDir() / "epivold").string());
  return runCommand(args, 20s);
}

TEST(Lifecycle, SigtermAnswersQueuedShuttingDownAndExitsZero) {
  Daemon daemon;
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", slowScene()));
  const std::set<std::string> ids = {"running", "queued-1", "queued-2"};
  for (const std::string& id : ids) client.send(id, slowRender());
  for (int i = 0; i < 3; ++i) as<protocol::AcceptedReply>(client.receive());

  const auto start = Clock::now();
  daemon.process().signal(SIGTERM);
  const Finals finals = collectFinals(client, ids);
  for (const char* id : {"queued-1", "queued-2"}) {
    ASSERT_NE(finals.error(id), nullptr) << id;
    EXPECT_EQ(finals.error(id)->code, ErrorCode::ShuttingDown);
    EXPECT_TRUE(finals.error(id)->retryable);
  }
  // The running render ends at its next stop check: after its frame, before its first slice.
  ASSERT_NE(finals.error("running"), nullptr);
  EXPECT_EQ(finals.error("running")->code, ErrorCode::ShuttingDown);
  EXPECT_EQ(daemon.process().wait(10s), 0) << daemon.log();
  EXPECT_LT(Clock::now() - start, 5s);
}

TEST(Lifecycle, ShutdownTimeoutBoundsALongFrame) {
  Daemon daemon{{.args = {"--shutdown-timeout", "0.5"}}};
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", slowScene()));
  client.send("long", slowRender(400));  // a frame of seconds on llvmpipe
  client.send("queued", slowRender());
  as<protocol::AcceptedReply>(client.receive());
  as<protocol::AcceptedReply>(client.receive());
  // Stop while the long frame renders (stats answer from the I/O thread meanwhile).
  waitForStats(client, [](const auto& s) { return s.active == 1; });

  const auto start = Clock::now();
  daemon.process().signal(SIGTERM);
  const protocol::DecodedReply queued = client.receive();
  EXPECT_EQ(queued.id, "queued");
  EXPECT_EQ(errorOf(queued).code, ErrorCode::ShuttingDown);
  EXPECT_EQ(daemon.process().wait(5s), 0);
  // The bound, plus the time the process takes to exit.
  EXPECT_LT(Clock::now() - start, 1500ms);
  EXPECT_NE(daemon.log().find("did not end within 500 ms"), std::string::npos) << daemon.log();
}

TEST(Lifecycle, NonLoopbackBindNeedsCurveOrInsecure) {
  for (const std::string endpoint :
       {"tcp://0.0.0.0:7999", "tcp://*:7999", "tcp://10.1.2.3:7999", "tcp://eth0:7999"}) {
    const CommandResult refused = runDaemon({"--bind", endpoint});
    EXPECT_EQ(refused.exitCode, 2) << endpoint;
    EXPECT_NE(refused.output.find("refusing to bind " + endpoint + " without CURVE"),
              std::string::npos)
        << refused.output;
  }
  // With --insecure it serves, on every interface, loopback included.
  Daemon daemon{{.args = {"--insecure"}, .tcp = true, .tcpBindHost = "0.0.0.0"}};
  Client client(daemon.endpoint());
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("p", protocol::PingRequest{})));
}

// The README allows --bind tcp://localhost:PORT; before, libzmq read "localhost" as an
// interface name and the daemon exited with "No such device".
TEST(Lifecycle, BindsLocalhostByName) {
  Daemon daemon{{.tcp = true, .tcpBindHost = "localhost"}};
  Client client(daemon.endpoint());
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("p", protocol::PingRequest{})));
}

TEST(Lifecycle, ServesLoopbackTcp) {
  Daemon daemon{{.tcp = true}};
  const CommandResult ping = daemon.client({"ping"});
  EXPECT_EQ(ping.exitCode, 0) << ping.output;
  EXPECT_NE(ping.output.find("pong from tcp://127.0.0.1:"), std::string::npos) << ping.output;
}

TEST(Lifecycle, BadFlagsAreRefusedAtStartup) {
  TempDir dir;
  writeText(dir.path() / "empty.allow", "# nobody\n");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--max-views", "0"}, "--max-views"},
      {{"--max-queue", "0"}, "--max-queue"},
      {{"--max-message", "1000"}, "--max-message"},
      {{"--shutdown-timeout", "0"}, "--shutdown-timeout"},
      {{"--allow", (dir.path() / "empty.allow").string()}, "go together"},
      {{"--scene-root", (dir.path() / "missing").string()}, "scene-root"},
      {{"--log-level", "loud"}, "log-level"},
  };
  for (const auto& [args, mentions] : cases) {
    const CommandResult result = runDaemon(args);
    EXPECT_NE(result.exitCode, 0) << args[0];
    EXPECT_NE(result.output.find(mentions), std::string::npos) << result.output;
  }
}

TEST(Lifecycle, ASecondDaemonCannotTakeAnEndpoint) {
  // ipc:// too, where libzmq itself would replace the first daemon's socket file.
  for (const bool tcp : {false, true}) {
    Daemon first{{.tcp = tcp}};
    const CommandResult second = runDaemon({"--bind", first.endpoint()});
    EXPECT_EQ(second.exitCode, 1);
    EXPECT_NE(second.output.find("cannot bind " + first.endpoint()), std::string::npos)
        << second.output;
    Client client(first.endpoint());
    EXPECT_NO_THROW(as<protocol::PongReply>(client.call("p", protocol::PingRequest{})));
  }
}

TEST(Lifecycle, ScenesAreEvictedLeastRecentlyUsedUnderTheBudget) {
  // The registry checks a scene's estimate before upload; the daemon reports the same number.
  const std::uint64_t cube = builtinScene("cube", 0).estimatedGpuBytes();
  const std::uint64_t slow = builtinScene("atrium", 0).estimatedGpuBytes();
  Daemon daemon{{.args = {"--gpu-budget", std::to_string(slow + cube + cube / 2)}}};
  Client client(daemon.endpoint());
  ASSERT_EQ(as<protocol::SceneLoadedReply>(client.call("1", slowScene())).scene.gpuBytes, slow);
  ASSERT_EQ(
      as<protocol::SceneLoadedReply>(client.call("2", builtinLoad("a", "cube"))).scene.gpuBytes,
      cube);

  // "a" is the least recently used, but a queued render needs it: "slow" goes instead.
  client.send("busy", slowRender(16));
  client.send("load-b", builtinLoad("b", "cube"));
  client.send("render-a", tinyRender("a", 2));
  const Finals finals = collectFinals(client, {"busy", "load-b", "render-a"});
  as<protocol::DoneReply>(finals.replies.at("busy"));
  as<protocol::SceneLoadedReply>(finals.replies.at("load-b"));
  as<protocol::DoneReply>(finals.replies.at("render-a"));
  auto scenes = as<protocol::ScenesReply>(client.call("3", protocol::ListScenesRequest{})).scenes;
  ASSERT_EQ(scenes.size(), 2u);
  EXPECT_EQ(scenes[0].name, "a");
  EXPECT_EQ(scenes[1].name, "b");

  // Now "a" (just rendered) is newer than "b": making room for "slow" again evicts "b".
  as<protocol::SceneLoadedReply>(client.call("4", slowScene()));
  scenes = as<protocol::ScenesReply>(client.call("5", protocol::ListScenesRequest{})).scenes;
  ASSERT_EQ(scenes.size(), 2u);
  EXPECT_EQ(scenes[0].name, "a");
  EXPECT_EQ(scenes[1].name, "slow");

  // A scene over the whole budget is refused without evicting anything.
  const protocol::ErrorInfo tooBig = errorOf(client.call("6", builtinLoad("big", "atrium", 1)));
  EXPECT_EQ(tooBig.code, ErrorCode::TooLarge);
  EXPECT_NE(tooBig.message.find("bytes, limit"), std::string::npos) << tooBig.message;
  EXPECT_EQ(
      as<protocol::ScenesReply>(client.call("7", protocol::ListScenesRequest{})).scenes.size(), 2u);
}

}  // namespace
}  // namespace epivol::e2e
