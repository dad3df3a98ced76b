// Asking again for the last frame (issue 10, item 4, the daemon's part; server/README.md,
// "The last frame"): a render that differs from the last one only in refocus or its output
// (kind, format, grid, calibration) reads the kept volume again instead of rendering, and the
// kept frame counts in --gpu-budget, dropped before any scene is evicted.
#include <gtest/gtest.h>

#include <algorithm>

#include "DaemonFixture.h"
#include "epivol/Calibration.h"
#include "epivol/Renderer.h"

namespace epivol::e2e {
namespace {

using protocol::ImageFormat;
using protocol::OutputKind;

RenderResult render(Client& client, const protocol::RenderRequest& request, const std::string& id) {
  client.send(id, request);
  RenderResult result = collectRender(client, id, 60s);
  if (result.error()) ADD_FAILURE() << id << ": " << result.error()->message;
  return result;
}

// The stages of done other than the readback ("output"): empty when nothing was rendered.
std::vector<std::string> renderStages(const RenderResult& result) {
  std::vector<std::string> names;
  for (const auto& [name, ms] : as<protocol::DoneReply>(result.final).stagesMs)
    if (name != "output") names.push_back(name);
  return names;
}

bool rendered(const RenderResult& result) { return !renderStages(result).empty(); }

protocol::RenderRequest quiltRequest() {
  protocol::RenderRequest request;
  request.scene = "cube";
  request.width = 32;
  request.height = 24;
  request.pipeline = protocol::Pipeline::Deferred;
  request.rail.views = 8;
  request.rail.center = protocol::Vec3{0.3, 0.4, 6};
  request.rail.target = protocol::Vec3{0, 0, 0};
  request.rail.baseline = 1.2;
  request.output = {OutputKind::Quilt, ImageFormat::Png, protocol::Grid{4, 2}};
  return request;
}

TEST(Reuse, OnlyReadOptionsChangedReadsTheLastFrameAgain) {
  Daemon daemon;
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube", 0)));
  protocol::RenderRequest request = quiltRequest();
  const RenderResult first = render(client, request, "first");
  ASSERT_TRUE(rendered(first));
  EXPECT_TRUE(std::ranges::count(renderStages(first), "gbuffer")) << "deferred renders a G-buffer";

  request.refocus = 4;
  const RenderResult refocused = render(client, request, "refocused");
  EXPECT_EQ(renderStages(refocused), std::vector<std::string>{}) << "refocus alone rendered again";
  ASSERT_TRUE(refocused.quilt && first.quilt);
  EXPECT_NE(refocused.quilt->second, first.quilt->second) << "the refocus was not applied";

  request.output = {OutputKind::Slices, ImageFormat::Rgba8, std::nullopt};
  const RenderResult slices = render(client, request, "slices");
  EXPECT_FALSE(rendered(slices));
  EXPECT_EQ(slices.slices.size(), 8u);
  request.output = {OutputKind::Native, ImageFormat::Png, std::nullopt,
                    parseCalibration(R"({"pitch": {"value": 50}, "slope": {"value": -7},
                      "center": {"value": 0.3}, "DPI": {"value": 324}, "screenW": {"value": 64},
                      "screenH": {"value": 48}, "flipImageX": {"value": 0}, "invView": {"value": 1}})")};
  const RenderResult native = render(client, request, "native");
  EXPECT_FALSE(rendered(native));
  EXPECT_TRUE(native.native);

  // Anything that changes the volume renders: a renderer option, the rail.
  request = quiltRequest();
  request.settings.specular = true;
  EXPECT_TRUE(rendered(render(client, request, "specular")));
  request.settings.specular = false;
  request.rail.baseline = 1.0;
  EXPECT_TRUE(rendered(render(client, request, "rail")));

  // Back to the first rail, refocused: rendered afresh (the last frame is another rail's), and
  // byte for byte what the reused read gave, so reuse returns what a render would.
  request = quiltRequest();
  request.refocus = 4;
  const RenderResult fresh = render(client, request, "fresh");
  EXPECT_TRUE(rendered(fresh));
  ASSERT_TRUE(fresh.quilt);
  EXPECT_EQ(fresh.quilt->second, refocused.quilt->second);
  // The identical request again is the plainest case of all.
  const RenderResult again = render(client, request, "again");
  EXPECT_FALSE(rendered(again));
  ASSERT_TRUE(again.quilt);
  EXPECT_EQ(again.quilt->second, fresh.quilt->second);

  // A scene unloaded and loaded again under the same name is another residency: rendered.
  as<protocol::SceneUnloadedReply>(client.call("unload", protocol::UnloadSceneRequest{"cube"}));
  as<protocol::SceneLoadedReply>(client.call("reload", builtinLoad("cube", "cube", 0)));
  EXPECT_TRUE(rendered(render(client, request, "reloaded")));
}

TEST(Reuse, TheKeptFrameCountsInTheGpuBudgetAndGoesFirst) {
  // Slices of 8 views of 256 x 192, deferred: the frame the daemon keeps is the renderer's cost
  // model's gpuBytes for it (volume, G-buffer, readback target; no GL limit enters for deferred).
  protocol::RenderRequest request = quiltRequest();
  request.width = 256;
  request.height = 192;
  request.output = {OutputKind::Slices, ImageFormat::Rgba8, std::nullopt};
  RenderOptions options;
  options.pipeline = Pipeline::Deferred;
  options.width = 256;
  options.height = 192;
  RenderLimits limits;
  limits.maxTextureSize = limits.maxArrayLayers = limits.maxFramebufferLayers = 16384;
  const std::uint64_t frame = estimateFrame(limits, options, 8).gpuBytes;

  std::uint64_t cube = 0, atrium = 0;
  {  // What the two scenes occupy once resident (the registry counts these).
    Daemon probe;
    Client client(probe.endpoint());
    cube = as<protocol::SceneLoadedReply>(client.call("c", builtinLoad("cube", "cube", 0))).scene.gpuBytes;
  }
  const std::uint64_t atriumEstimate = builtinScene("atrium", 0).estimatedGpuBytes();
  // Room for the cube and the frame, or the cube and the atrium, but not all three.
  const std::uint64_t budget = cube + std::max(frame, atriumEstimate) + std::min(frame, atriumEstimate) / 2;
  Daemon daemon(Daemon::Options{.args = {"--gpu-budget", std::to_string(budget)}});
  Client client(daemon.endpoint());
  as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube", 0)));
  EXPECT_TRUE(rendered(render(client, request, "first")));
  EXPECT_FALSE(rendered(render(client, request, "kept"))) << "the frame fits beside the cube";

  // Loading the atrium needs the frame's room: the frame goes, the cube stays.
  atrium = as<protocol::SceneLoadedReply>(client.call("atrium", builtinLoad("atrium", "atrium", 0)))
               .scene.gpuBytes;
  const auto scenes = as<protocol::ScenesReply>(client.call("list", protocol::ListScenesRequest{})).scenes;
  EXPECT_EQ(scenes.size(), 2u) << "a scene was evicted while a kept frame could go instead";
  EXPECT_TRUE(rendered(render(client, request, "dropped"))) << "the dropped frame was reused";
  // Beside both scenes the frame does not fit the budget, so it is not kept at all.
  if (cube + atrium + frame > budget) {
    EXPECT_TRUE(rendered(render(client, request, "unkept")));
  }
  EXPECT_GT(cube + atrium + frame, budget) << "the budget did not exclude all three (" << cube
                                           << " + " << atrium << " + " << frame << ")";
}

}  // namespace
}  // namespace epivol::e2e
