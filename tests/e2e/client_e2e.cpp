// epivol-client against the real daemon: every command, renders written to files, exit codes
// and messages when the server answers with an error, is down, or appears late; Ctrl-C cancels.
#include <gtest/gtest.h>

#include "DaemonFixture.h"
#include "epivol/ImageIO.h"
#include "epivol/QuiltMetadata.h"

namespace epivol::e2e {
namespace {

bool contains(const CommandResult& result, const std::string& text) {
  return result.output.find(text) != std::string::npos;
}

TEST(ClientCommands, PingLoadListStatsUnload) {
  Daemon daemon;
  CommandResult r = daemon.client({"ping"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "pong from " + daemon.endpoint() + ": epivold 0.1.0 on ")) << r.output;

  r = daemon.client({"load", "--builtin", "cube"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "loaded cube: 48 triangles")) << r.output;
  const std::vector<std::uint8_t> glb = triangleGlb();
  std::ofstream(daemon.dir() / "tri.glb", std::ios::binary)
      .write(reinterpret_cast<const char*>(glb.data()), static_cast<std::streamsize>(glb.size()));
  fs::copy_file(daemon.dir() / "tri.glb", daemon.sceneRoot() / "tri.glb");
  r = daemon.client({"load", "--glb", (daemon.dir() / "tri.glb").string(), "--name", "upload"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  r = daemon.client({"load", "--path", "tri.glb"});  // named after the file: "tri"
  EXPECT_EQ(r.exitCode, 0) << r.output;

  r = daemon.client({"list"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "cube\t48 triangles")) << r.output;
  EXPECT_TRUE(contains(r, "tri\t1 triangles")) << r.output;
  EXPECT_TRUE(contains(r, "upload\t1 triangles")) << r.output;

  r = daemon.client({"stats"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "scenes 3\n")) << r.output;
  EXPECT_TRUE(contains(r, "active 0\n")) << r.output;

  r = daemon.client({"unload", "--name", "cube"});
  EXPECT_EQ(r.exitCode, 0) << r.output;
  r = daemon.client({"unload", "--name", "cube"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, "NOT_FOUND: no scene named \"cube\"")) << r.output;
}

TEST(ClientCommands, RenderWritesQuiltsWithTheirSuffix) {
  Daemon daemon;
  ASSERT_EQ(daemon.client({"load", "--builtin", "cube"}).exitCode, 0);
  const fs::path out = daemon.dir() / "out";
  fs::create_directories(out);
  CommandResult r =
      daemon.client({"render", "--scene", "cube", "--pipeline", "center", "--views", "6", "--size",
                     "32x24", "--quilt-grid", "3x2", "--quilt", (out / "cube.png").string()});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "rendered 6 views of 32x24 with center")) << r.output;
  const Image8 quilt = decodePng(readFile(out / "cube_qs3x2a1.3333.png"));
  EXPECT_EQ(quilt.width, 96);
  EXPECT_EQ(quilt.height, 48);

  r = daemon.client({"render", "--scene", "cube", "--views", "4", "--size", "32x24", "--quilt",
                     (out / "cube.exr").string()});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  const ImageF exr = decodeExr(readFile(out / "cube_qs2x2a1.3333.exr"));
  EXPECT_EQ(exr.width, 64);
  EXPECT_EQ(exr.height, 48);
  // Each quilt has its Looking Glass sidecar beside it.
  const QuiltMetadata sidecar = parseQuiltSidecar(
      readText(out / "cube_qs2x2a1.3333.json"), "cube_qs2x2a1.3333.json");
  EXPECT_EQ(sidecar.viewX, 2);
  EXPECT_EQ(sidecar.viewY, 2);
  EXPECT_EQ(sidecar.viewTotal, 4);
  EXPECT_TRUE(fs::exists(out / "cube_qs3x2a1.3333.json"));
  // Only the renamed finished files, no temporaries left behind by the atomic writes.
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 4);

  // The renderer's options and a device preset from the client's flags: Portrait's 8x6 grid and
  // aspect at a small tile, a Z channel, and the geometry interpolator.
  const fs::path lkg = daemon.dir() / "lkg";
  r = daemon.client({"render", "--scene", "cube", "--device", "portrait", "--size", "12x16",
                     "--specular", "on", "--depth", "--interpolator", "geometry", "--max-layers",
                     "4", "--quilt", (lkg / "cube.exr").string()});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "rendered 48 views of 12x16 with dual")) << r.output;
  const std::vector<std::uint8_t> bytes = readFile(lkg / "cube_qs8x6a0.75.exr");
  const ImageF portrait = decodeExr(bytes);
  EXPECT_EQ(portrait.width, 8 * 12);
  EXPECT_EQ(portrait.height, 6 * 16);
  EXPECT_TRUE(portrait.hasDepth()) << "--depth did not reach the server";
  const auto attributes = readExrQuiltMetadata(bytes);
  ASSERT_TRUE(attributes);
  EXPECT_EQ(attributes->viewX, 8);
  EXPECT_EQ(attributes->viewY, 6);
  EXPECT_DOUBLE_EQ(attributes->aspect, 0.75);
  r = daemon.client({"render", "--scene", "cube", "--views", "2", "--size", "8x8", "--depth",
                     "--quilt", (lkg / "flat.png").string()});
  EXPECT_EQ(r.exitCode, 1) << r.output;
  EXPECT_TRUE(contains(r, "BAD_REQUEST: depth needs output.format exr")) << r.output;
}

TEST(ClientCommands, RenderWritesViewFiles) {
  Daemon daemon;
  ASSERT_EQ(daemon.client({"load", "--builtin", "cube"}).exitCode, 0);
  const fs::path views = daemon.dir() / "views";
  CommandResult r = daemon.client({"render", "--scene", "cube", "--views", "3", "--size", "32x24",
                                   "--views-out", views.string(), "--camera", "0,0,6", "--target",
                                   "0,0,0", "--baseline", "0.4", "--focus", "6"});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_TRUE(contains(r, "wrote 3 views to " + views.string())) << r.output;
  for (int v = 0; v < 3; ++v) {
    const Image8 image = decodePng(readFile(views / ("view_00" + std::to_string(v) + ".png")));
    EXPECT_EQ(image.width, 32);
    EXPECT_EQ(image.height, 24);
  }
  r = daemon.client({"render", "--scene", "cube", "--views", "2", "--size", "32x24", "--views-out",
                     views.string(), "--views-format", "rgba8"});
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_EQ(fs::file_size(views / "view_001.rgba"), 32u * 24 * 4);
}

TEST(ClientCommands, ErrorsAndBadFlagsExitOne) {
  Daemon daemon;
  CommandResult r = daemon.client({"render", "--scene", "nothing", "--views", "2"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, "NOT_FOUND")) << r.output;
  r = daemon.client({"render", "--scene", "x", "--camera", "0,0,5"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, "--camera and --target go together")) << r.output;
  r = daemon.client({"render", "--scene", "x", "--size", "big"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, "--size")) << r.output;
  r = daemon.client({"render", "--scene", "x", "--quilt", "q.jpg"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, ".png or .exr")) << r.output;
  r = daemon.client({"load", "--name", "x"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(contains(r, "load needs a source")) << r.output;
}

TEST(ClientCommands, ServerDownExitsTwoWithAClearMessage) {
  TempDir dir;
  const std::string client = (binDir() / "epivol-client").string();
  for (const std::string& endpoint :
       {"ipc://" + (dir.path() / "nobody.sock").string(), std::string("tcp://127.0.0.1:1")}) {
    const auto start = Clock::now();
    const CommandResult r =
        runCommand({client, "--server", endpoint, "--timeout", "0.3", "--retries", "1", "ping"});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_TRUE(contains(r, "cannot reach epivold at " + endpoint)) << r.output;
    // Two tries of 0.3 s, then it gives up: bounded, not hanging.
    EXPECT_LT(Clock::now() - start, 5s);
  }
}

TEST(ClientCommands, RetriesUntilTheServerAppears) {
  TempDir dir;
  const std::string socket = (dir.path() / "late.sock").string();
  Process client({(binDir() / "epivol-client").string(), "--server", "ipc://" + socket, "--timeout",
                  "0.5", "--retries", "20", "ping"},
                 dir.path() / "client.log");
  std::this_thread::sleep_for(700ms);
  Daemon daemon{{.ipcPath = socket}};
  EXPECT_EQ(client.wait(20s), 0) << readText(dir.path() / "client.log");
  EXPECT_NE(readText(dir.path() / "client.log").find("retrying"), std::string::npos);
}

TEST(ClientCommands, CtrlCCancelsTheRenderOnTheServer) {
  Daemon daemon{{.logLevel = "info"}};
  Client watcher(daemon.endpoint());
  as<protocol::SceneLoadedReply>(watcher.call("load", slowScene()));
  Process client({(binDir() / "epivol-client").string(), "--server", daemon.endpoint(), "render",
                  "--scene", "slow", "--pipeline", "deferred", "--size", "64x48", "--views", "400",
                  "--views-out", (daemon.dir() / "views").string()},
                 daemon.dir() / "client.log");
  waitForStats(watcher, [](const auto& s) { return s.active == 1; });
  client.signal(SIGINT);
  EXPECT_EQ(client.wait(20s), 130) << readText(daemon.dir() / "client.log");
  EXPECT_NE(readText(daemon.dir() / "client.log").find("CANCELLED"), std::string::npos);
  EXPECT_TRUE(daemon.logShows("CANCELLED: cancelled by a cancel request")) << daemon.log();
  waitForStats(watcher, [](const auto& s) { return s.active == 0; });
}

}  // namespace
}  // namespace epivol::e2e
