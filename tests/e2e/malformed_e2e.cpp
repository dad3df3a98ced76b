// Bad input of every kind gets the right error code (with the request's id where it could be
// read, null where not) and the daemon goes on serving the same connection.
#include <gtest/gtest.h>

#include "DaemonFixture.h"

namespace epivol::e2e {
namespace {

using protocol::OutputKind;

// Small limits, so that exceeding them costs nothing; --max-message above the protocol's frame
// size so the decoder's own frame check can be reached (ZeroMQ's limit is tested on its own).
const std::vector<std::string> kLimits = {"--max-views",  "64",   "--max-pixels",  "200000",
                                          "--max-upload", "1MiB", "--max-message", "20MiB"};

std::string renderHeader(const std::string& rail = R"({"views":4})",
                         const std::string& size = "[32,24]",
                         const std::string& output = R"({"kind":"slices","format":"rgba8"})",
                         const std::string& pipeline = R"("center")") {
  return R"({"type":"render","id":"r","scene":"cube","size":)" + size + R"(,"pipeline":)" +
         pipeline + R"(,"rail":)" + rail + R"(,"output":)" + output + "}";
}

class Malformed : public ::testing::Test {
 protected:
  void SetUp() override {
    as<protocol::SceneLoadedReply>(client.call("load", builtinLoad("cube", "cube")));
  }

  // Sends raw frames and checks the error, then that the connection is still served.
  void expectRejected(const std::vector<std::string>& frames, ErrorCode code,
                      const std::optional<std::string>& id, const std::string& mentions = "") {
    client.sendText(frames);
    expectError(client.receive(), code, id, mentions);
  }
  void expectLoadRejected(const protocol::LoadSceneRequest& request, ErrorCode code,
                          const std::string& mentions = "",
                          std::span<const std::uint8_t> payload = {}) {
    client.send("load-bad", request, payload);
    expectError(client.receive(), code, "load-bad", mentions);
  }
  void expectError(const protocol::DecodedReply& reply, ErrorCode code,
                   const std::optional<std::string>& id, const std::string& mentions) {
    EXPECT_EQ(reply.id, id);
    const protocol::ErrorInfo& error = errorOf(reply);
    EXPECT_EQ(error.code, code) << error.message;
    EXPECT_NE(error.message.find(mentions), std::string::npos) << error.message;
    // Paths are the client's, relative to the scene root; where the root is stays private.
    EXPECT_EQ(error.message.find(fs::canonical(daemon.sceneRoot()).string()), std::string::npos)
        << error.message;
    EXPECT_NO_THROW(as<protocol::PongReply>(client.call("alive", protocol::PingRequest{})));
  }

  Daemon daemon{{.args = kLimits}};
  Client client{daemon.endpoint()};
};

TEST_F(Malformed, Framing) {
  const std::string ping = R"({"type":"ping","id":"1"})";
  expectRejected({"XXXX", ping}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV2", ping}, ErrorCode::UnsupportedVersion, std::nullopt);
  expectRejected({"EPV1"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({""}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", ""}, ErrorCode::BadRequest, std::nullopt);
  // Past the header the id is known and kept.
  expectRejected({"EPV1", ping, "extra"}, ErrorCode::BadRequest, "1");
  expectRejected({"EPV1", ping, ""}, ErrorCode::BadRequest, "1");
  expectRejected({"EPV1", R"({"type":"load_scene","id":"2","name":"x","format":"glb"})"},
                 ErrorCode::BadRequest, "2");  // a glb load without its payload
}

TEST_F(Malformed, Headers) {
  expectRejected({"EPV1", "not json"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", "[1,2]"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping","id":"1","x":1e400})"}, ErrorCode::BadRequest,
                 std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping","id":NaN})"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping","id":"1","id":"2"})"}, ErrorCode::BadRequest,
                 std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping"})"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping","id":100})"}, ErrorCode::BadRequest, std::nullopt);
  expectRejected({"EPV1", "{\"type\":\"ping\",\"id\":\"\xff\"}"}, ErrorCode::BadRequest,
                 std::nullopt);
  expectRejected({"EPV1", R"({"type":"ping","id":"1","pad":")" + std::string(70000, 'x') + "\"}"},
                 ErrorCode::TooLarge, std::nullopt);
  expectRejected({"EPV1", R"({"type":"explode","id":"9"})"}, ErrorCode::BadRequest, "9", "explode");
  expectRejected({"EPV1", R"({"type":"ping","id":"3","extra":true})"}, ErrorCode::BadRequest, "3",
                 "extra");
}

TEST_F(Malformed, RenderFields) {
  expectRejected({"EPV1", renderHeader(R"({"views":4})", R"("big")")}, ErrorCode::BadRequest, "r",
                 "size");
  expectRejected({"EPV1", renderHeader(R"({"views":0})")}, ErrorCode::BadRequest, "r", "views");
  expectRejected({"EPV1", renderHeader(R"({"views":1e300})")}, ErrorCode::BadRequest, "r");
  expectRejected({"EPV1", renderHeader(R"({"views":99999999999})")}, ErrorCode::BadRequest, "r");
  expectRejected({"EPV1", renderHeader(R"({"views":4.0})")}, ErrorCode::BadRequest, "r");
  expectRejected({"EPV1", renderHeader(R"({"views":-4})")}, ErrorCode::BadRequest, "r");
  expectRejected({"EPV1", renderHeader(R"({"views":4,"baseline":"NaN"})")}, ErrorCode::BadRequest,
                 "r", "baseline");
  expectRejected({"EPV1", renderHeader(R"({"views":4,"fov_deg":-5})")}, ErrorCode::BadRequest, "r",
                 "fov_deg");
  expectRejected({"EPV1", renderHeader(R"({"views":4,"fov":40})")}, ErrorCode::BadRequest, "r",
                 "rail.fov");
  expectRejected({"EPV1", renderHeader(R"({"views":4,"center":[0,0,5]})")}, ErrorCode::BadRequest,
                 "r", "target");
  expectRejected({"EPV1", renderHeader(R"({"views":4})", "[32,24]", R"({"kind":"slices"})")},
                 ErrorCode::BadRequest, "r", "format");
  expectRejected({"EPV1", renderHeader(R"({"views":4})", "[32,24]",
                                       R"({"kind":"slices","format":"rgba8","grid":[2,2]})")},
                 ErrorCode::BadRequest, "r", "grid");
  expectRejected({"EPV1", renderHeader(R"({"views":4})", "[32,24]",
                                       R"({"kind":"slices","format":"rgba8"})", R"("raytrace")")},
                 ErrorCode::BadRequest, "r", "pipeline");
  expectRejected({"EPV1", renderHeader(R"({"views":4})", "[0,24]")}, ErrorCode::BadRequest, "r");
}

TEST_F(Malformed, RailGeometryIsCheckedAgainstTheScene) {
  // These decode, so they are accepted; the render thread finds the rail invalid.
  for (const std::string& rail :
       {std::string(R"({"views":4,"center":[0,0,5],"target":[0,0,5]})"),
        std::string(R"({"views":4,"center":[0,0,5],"target":[0,0,0],"up":[0,0,1]})"),
        std::string(R"({"views":4,"near":5,"far":4})")}) {
    SCOPED_TRACE(rail);
    client.sendText({"EPV1", renderHeader(rail)});
    const RenderResult result = collectRender(client, "r");
    ASSERT_NE(result.error(), nullptr);
    EXPECT_EQ(result.error()->code, ErrorCode::BadRequest) << result.error()->message;
    EXPECT_TRUE(result.slices.empty());
  }
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("alive", protocol::PingRequest{})));
}

TEST_F(Malformed, LimitsAreTooLargeWithNeededAndLimit) {
  expectRejected({"EPV1", renderHeader(R"({"views":65})")}, ErrorCode::TooLarge, "r",
                 "rail.views too large: needed 65 views, limit 64 views");
  expectRejected({"EPV1", renderHeader(R"({"views":1})", "[1000,1000]")}, ErrorCode::TooLarge, "r",
                 "needed 1000000 pixels, limit 200000 pixels");
  expectRejected({"EPV1", renderHeader(R"({"views":2})", "[64,64]",
                                       R"({"kind":"quilt","format":"png","grid":[8,8]})")},
                 ErrorCode::TooLarge, "r", "quilt");
  // Huge sizes are refused from the numbers alone, nothing is allocated for them.
  expectRejected({"EPV1", renderHeader(R"({"views":64})", "[2147483647,2147483647]")},
                 ErrorCode::TooLarge, "r");
}

TEST_F(Malformed, ScenesThatDoNotExist) {
  client.send("r", tinyRender("no-such-scene"));
  const protocol::DecodedReply reply = client.receive();
  EXPECT_EQ(errorOf(reply).code, ErrorCode::NotFound);  // refused before `accepted`
  expectLoadRejected({"x", protocol::LoadSceneRequest::FromPath{"missing.glb"}},
                     ErrorCode::NotFound);
  expectLoadRejected({"x", protocol::LoadSceneRequest::Builtin{"teapot", std::nullopt}},
                     ErrorCode::BadRequest, "teapot");
  expectLoadRejected({"x", protocol::LoadSceneRequest::Builtin{"atrium", 99}},
                     ErrorCode::BadRequest);
}

TEST_F(Malformed, PathsLeavingTheSceneRootAreForbidden) {
  const fs::path outside = daemon.dir() / "outside.glb";
  const std::vector<std::uint8_t> glb = triangleGlb();
  std::ofstream(outside, std::ios::binary)
      .write(reinterpret_cast<const char*>(glb.data()), static_cast<std::streamsize>(glb.size()));
  fs::create_symlink(outside, daemon.sceneRoot() / "link.glb");
  fs::create_directory_symlink(daemon.dir(), daemon.sceneRoot() / "up");

  expectRejected({"EPV1", R"({"type":"load_scene","id":"l","name":"x","path":"../outside.glb"})"},
                 ErrorCode::Forbidden, "l");
  expectRejected({"EPV1", R"({"type":"load_scene","id":"l","name":"x","path":"/etc/passwd"})"},
                 ErrorCode::Forbidden, "l");
  expectLoadRejected({"x", protocol::LoadSceneRequest::FromPath{"link.glb"}}, ErrorCode::Forbidden,
                     "leaves the scene root");
  expectLoadRejected({"x", protocol::LoadSceneRequest::FromPath{"up/outside.glb"}},
                     ErrorCode::Forbidden, "leaves the scene root");
}

TEST_F(Malformed, BrokenSceneFilesAreBadRequests) {
  writeText(daemon.sceneRoot() / "bad.gltf", "{ this is not glTF");
  expectLoadRejected({"x", protocol::LoadSceneRequest::FromPath{"bad.gltf"}},
                     ErrorCode::BadRequest);
  const std::string junk = "glTF but not really";
  expectLoadRejected({"x", protocol::LoadSceneRequest::Glb{}}, ErrorCode::BadRequest, "",
                     {reinterpret_cast<const std::uint8_t*>(junk.data()), junk.size()});
  // Every malformed glTF of the loader's own test corpus.
  for (const auto& entry : fs::directory_iterator(fs::path(EPIVOL_TEST_DATA) / "malformed")) {
    SCOPED_TRACE(entry.path().filename().string());
    fs::copy_file(entry.path(), daemon.sceneRoot() / entry.path().filename());
    expectLoadRejected({"x", protocol::LoadSceneRequest::FromPath{entry.path().filename()}},
                       ErrorCode::BadRequest);
  }
}

TEST_F(Malformed, OversizedPayloads) {
  const std::vector<std::uint8_t> overUpload((1 << 20) + 1, 0);
  expectLoadRejected({"x", protocol::LoadSceneRequest::Glb{}}, ErrorCode::TooLarge,
                     "needed 1048577 bytes, limit 1048576 bytes", overUpload);
  // One frame over the protocol's 16 MiB (but under --max-message).
  protocol::Frames frames = protocol::encodeRequest(
      "big", protocol::LoadSceneRequest{"x", protocol::LoadSceneRequest::Glb{}},
      std::vector<std::uint8_t>(16, 0));
  frames[2].assign((16u << 20) + 1, 0);
  client.sendFrames(frames);
  expectError(client.receive(), ErrorCode::TooLarge, "big", "");
}

TEST_F(Malformed, FrameOverMaxMessageDropsOnlyThatConnection) {
  Client flooder(daemon.endpoint());
  flooder.sendText({"EPV1", R"({"type":"ping","id":"1"})", std::string(21u << 20, 'x')});
  // ZeroMQ closes the connection on the oversized frame: nothing is answered, nothing is kept.
  EXPECT_FALSE(flooder.tryReceive(1s));
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("alive", protocol::PingRequest{})));
  Client fresh(daemon.endpoint());
  EXPECT_NO_THROW(as<protocol::PongReply>(fresh.call("alive", protocol::PingRequest{})));
}

// A request reusing an in-flight id, of any type, is refused with an error that has no id (so no
// client can take it for the running request's final reply) and names the id in duplicate_id;
// the running request goes on untouched. Before: a second render got `error` with the id, then
// the first one's slices and done followed under it; a ping got `pong` with it.
TEST_F(Malformed, IdsInFlightMustBeUnique) {
  protocol::RenderRequest slow = tinyRender("cube", 64);
  slow.pipeline = protocol::Pipeline::Deferred;
  client.send("same", slow);
  client.send("same", slow);
  client.send("same", protocol::PingRequest{});
  client.send("same", protocol::StatsRequest{});
  client.send("same", protocol::CancelRequest{"same"});  // not run: the render is not cancelled
  client.send("same", protocol::ListScenesRequest{});
  int accepted = 0, slices = 0, done = 0, duplicates = 0;
  while (done < 1 || duplicates < 5) {
    const protocol::DecodedReply reply = client.receive();
    if (const auto* error = std::get_if<protocol::ErrorReply>(&*reply.message)) {
      EXPECT_EQ(error->error.code, ErrorCode::DuplicateId) << error->error.message;
      EXPECT_EQ(reply.id, std::nullopt);
      EXPECT_EQ(error->error.duplicateId, "same");
      if (error->error.code != ErrorCode::DuplicateId) break;
      ++duplicates;
      continue;
    }
    EXPECT_EQ(reply.id, "same");
    if (std::holds_alternative<protocol::AcceptedReply>(*reply.message)) ++accepted;
    if (std::holds_alternative<protocol::SliceReply>(*reply.message)) ++slices;
    if (std::holds_alternative<protocol::DoneReply>(*reply.message)) ++done;
    if (std::holds_alternative<protocol::PongReply>(*reply.message)) ADD_FAILURE() << "pong";
  }
  EXPECT_EQ(accepted, 1);
  EXPECT_EQ(slices, 64);
  EXPECT_EQ(done, 1);
  EXPECT_EQ(duplicates, 5);
  // Once the final reply is out the id is free again.
  EXPECT_NO_THROW(as<protocol::PongReply>(client.call("same", protocol::PingRequest{})));
}

}  // namespace
}  // namespace epivol::e2e
