// epivol-client: the reference client of epivold. Every protocol request as a subcommand, CURVE
// keys (and `keygen` to make them), renders written to files atomically. Exit codes: 0 done,
// 1 the server answered with an error (or a local failure: bad flag value, unwritable file),
// 2 no answer (server down, timeout, refused handshake), 130 a render cancelled with Ctrl-C.
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zmq.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "CliOptions.h"
#include "client/Connection.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Quilt.h"
#include "epivol/QuiltMetadata.h"
#include "epivol/protocol/Codec.h"
#include "epivol/protocol/CurveKeys.h"

namespace fs = std::filesystem;

namespace epivol::client {
namespace {

constexpr int kExitServerError = 1;
constexpr int kExitNoAnswer = 2;
constexpr int kExitCancelled = 130;

std::atomic<bool> interrupted{false};

std::string readText(const std::string& path) {
  const Bytes bytes = readFile(path);
  return {bytes.begin(), bytes.end()};
}

std::span<const std::uint8_t> asBytes(const std::string& text) {
  return {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()};
}

// ---- Keys -----------------------------------------------------------------------------------

int keygen(const std::string& prefix, bool force) {
  if (!zmq_has("curve")) throw Error("this libzmq was built without CURVE support");
  const fs::path keyPath = prefix + ".key", pubPath = prefix + ".pub";
  for (const fs::path& path : {keyPath, pubPath}) {
    if (!force && fs::exists(path)) {
      throw Error(path.string() + " exists; keys are not overwritten without --force");
    }
  }
  char publicKey[protocol::kCurveKeyChars + 1], secretKey[protocol::kCurveKeyChars + 1];
  if (zmq_curve_keypair(publicKey, secretKey) != 0) {
    throw Error(std::string("zmq_curve_keypair failed: ") + zmq_strerror(zmq_errno()));
  }
  // The secret key file is created private: a umask, not a chmod after the write, so it is
  // never readable by others, not even for a moment.
  const mode_t previous = umask(077);
  writeFileAtomic(keyPath, asBytes(protocol::formatKeyPairFile({publicKey, secretKey})));
  umask(previous);
  writeFileAtomic(pubPath, asBytes(protocol::formatPublicKeyFile(publicKey)));
  std::printf("wrote %s (keep it private) and %s\npublic key %s\n", keyPath.c_str(),
              pubPath.c_str(), publicKey);
  return 0;
}

// --server-key takes the key itself or a file holding it (a .pub from keygen).
std::string serverKey(const std::string& arg) {
  if (protocol::isZ85Key(arg)) return arg;
  const std::vector<std::string> keys = protocol::parseKeyList(readText(arg), arg);
  if (keys.size() != 1) {
    throw Error("--server-key " + arg + ": expected one public key, found " +
                std::to_string(keys.size()));
  }
  return keys.front();
}

protocol::CurveKeyPair clientKeys(const std::string& path) {
  protocol::CurveKeyPair keys = protocol::parseKeyPairFile(readText(path), path);
  char derived[protocol::kCurveKeyChars + 1] = {};
  if (zmq_curve_public(derived, keys.secretKey.c_str()) != 0 || keys.publicKey != derived) {
    throw Error(path + ": public-key does not belong to secret-key");
  }
  return keys;
}

// ---- Replies --------------------------------------------------------------------------------

template <class T>
const T* replyAs(const protocol::DecodedReply& reply) {
  return std::get_if<T>(&*reply.message);
}

// Prints an error reply and returns the exit code; 0 when the reply is no error.
int reportError(const protocol::DecodedReply& reply) {
  const auto* error = replyAs<protocol::ErrorReply>(reply);
  if (!error) return 0;
  std::fprintf(stderr, "epivol-client: %s: %s%s\n",
               std::string(protocol::errorCodeName(error->error.code)).c_str(),
               error->error.message.c_str(), error->error.retryable ? " (retry later)" : "");
  return kExitServerError;
}

// The expected reply type, or a message naming what came instead.
template <class T>
const T& expect(const protocol::DecodedReply& reply) {
  if (const T* typed = replyAs<T>(reply)) return *typed;
  throw Error("unexpected reply " + std::string(protocol::messageType(*reply.message)) +
              " (expected " + std::string(T::kType) + ")");
}

// ---- Subcommands ----------------------------------------------------------------------------

struct LoadArgs {
  std::string name, builtin, path, glb;
  std::optional<int> detail;
};

int load(Connection& connection, const LoadArgs& args) {
  if (args.builtin.empty() && args.path.empty() && args.glb.empty()) {
    throw Error("load needs a source: --builtin, --path or --glb");
  }
  protocol::LoadSceneRequest request;
  Bytes payload;
  if (!args.builtin.empty()) {
    request.source = protocol::LoadSceneRequest::Builtin{args.builtin, args.detail};
  } else if (!args.path.empty()) {
    request.source = protocol::LoadSceneRequest::FromPath{args.path};
  } else {
    payload = readFile(args.glb);
    request.source = protocol::LoadSceneRequest::Glb{};
  }
  const std::string& source = !args.builtin.empty() ? args.builtin
                              : !args.path.empty()  ? args.path
                                                    : args.glb;
  request.name = args.name.empty() ? fs::path(source).stem().string() : args.name;
  const protocol::DecodedReply reply = connection.call(request, payload);
  if (const int code = reportError(reply)) return code;
  const protocol::SceneInfo& scene = expect<protocol::SceneLoadedReply>(reply).scene;
  std::printf("loaded %s: %llu triangles, %llu GPU bytes\n", scene.name.c_str(),
              static_cast<unsigned long long>(scene.triangles),
              static_cast<unsigned long long>(scene.gpuBytes));
  return 0;
}

struct RenderArgs {
  std::string scene;
  std::string pipeline = "dual";
  cli::RailFlags rail;
  cli::ViewFlags view;
  cli::RenderFlags render;
  std::string quilt, viewsOut;
  std::string viewsFormat = "png";
  double timeoutS = 120;
  bool quiet = false;
};

// The rail as the protocol carries it: only what the flags give, the server frames the rest
// from the scene (the client does not know the scene's bounds).
protocol::RailSpec railSpec(const cli::RailFlags& flags) {
  protocol::RailSpec rail;
  rail.views = flags.views.value_or(48);
  if (flags.camera.empty() != flags.target.empty()) {
    throw Error(
        "--camera and --target go together here (without both the server frames the "
        "scene)");
  }
  const auto toVec3 = [](const glm::dvec3& v) { return protocol::Vec3{v.x, v.y, v.z}; };
  if (!flags.camera.empty()) {
    rail.center = toVec3(cli::parseVec3("--camera", flags.camera));
    rail.target = toVec3(cli::parseVec3("--target", flags.target));
  }
  if (!flags.up.empty()) rail.up = toVec3(cli::parseVec3("--up", flags.up));
  if (flags.fov) rail.fovDeg = *flags.fov;
  rail.baseline = flags.baseline;
  rail.focus = flags.focus;
  rail.nearPlane = flags.nearPlane;
  rail.farPlane = flags.farPlane;
  if (flags.viewCone) {
    if (!flags.focus) throw Error("--view-cone needs --focus");
    if (flags.baseline) throw Error("--view-cone and --baseline both set the baseline: give one");
    rail.baseline = baselineFromViewCone(*flags.focus, *flags.viewCone);
  }
  return rail;
}

// "received 3/8 views" on one redrawn line, only when stderr is a terminal.
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled && isatty(STDERR_FILENO)) {}
  void update(int done, int total) const {
    if (!enabled_) return;
    std::fprintf(stderr, "\rreceived %d/%d views", done, total);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  bool enabled_;
};

void onInterrupt(int) { interrupted = true; }

int render(Connection& connection, RenderArgs args) {
  // The preset is resolved here with the server's table, so the request says every value; the
  // device name travels too, for the display's aspect.
  const protocol::DevicePreset* device = cli::deviceFromFlags(args.render);
  if (device) cli::applyDevice(*device, args.rail, args.view);
  const glm::ivec2 size = cli::viewSize(args.view);
  protocol::RenderRequest request;
  request.scene = args.scene;
  if (device) request.device = std::string(device->name);
  request.settings = cli::renderSettings(args.render);
  request.width = size.x;
  request.height = size.y;
  const auto pipeline = protocol::parsePipeline(args.pipeline);
  if (!pipeline) {
    throw Error("--pipeline: unknown '" + args.pipeline + "' (deferred, multiview, center, dual, hierarchical)");
  }
  request.pipeline = *pipeline;
  request.rail = railSpec(args.rail);
  request.refocus = cli::refocusFromFlags(args.render);
  const std::optional<Calibration> calibration = cli::calibrationFromFlags(args.render);
  const std::string& nativePath = args.render.native;
  if ((!args.quilt.empty()) + (!args.viewsOut.empty()) + (!nativePath.empty()) > 1) {
    throw Error("one render makes a quilt, views or a native image: give one of --quilt, "
                "--views-out, --native");
  }
  // The default lies apart from `epivol render`'s out/<scene>.png, so the two never overwrite
  // each other.
  const std::string quiltPath =
      args.viewsOut.empty() && args.quilt.empty() && nativePath.empty()
          ? (fs::path("out") / "client" / (args.scene + ".png")).string()
          : args.quilt;
  std::string viewsExtension;
  if (calibration) {
    request.output.kind = protocol::OutputKind::Native;
    request.output.calibration = *calibration;
    request.output.format = fs::path(nativePath).extension() == ".png" ? protocol::ImageFormat::Png
                                                                       : protocol::ImageFormat::Exr;
    if (const auto dir = fs::path(nativePath).parent_path(); !dir.empty()) fs::create_directories(dir);
  } else if (!quiltPath.empty()) {
    request.output.kind = protocol::OutputKind::Quilt;
    const std::string ext = fs::path(quiltPath).extension().string();
    if (ext != ".png" && ext != ".exr")
      throw Error("--quilt: '" + quiltPath + "' must end in .png or .exr");
    request.output.format = ext == ".png" ? protocol::ImageFormat::Png : protocol::ImageFormat::Exr;
    if (const auto dir = fs::path(quiltPath).parent_path(); !dir.empty()) fs::create_directories(dir);
    if (!args.view.quiltGrid.empty()) {
      const QuiltGrid grid = cli::parseGrid("--quilt-grid", args.view.quiltGrid);
      request.output.grid = protocol::Grid{grid.cols, grid.rows};
    }
  } else {
    request.output.kind = protocol::OutputKind::Slices;
    const auto format = protocol::parseImageFormat(args.viewsFormat);
    if (!format)
      throw Error("--views-format: expected png, exr or rgba8, got '" + args.viewsFormat + "'");
    request.output.format = *format;
    viewsExtension = *format == protocol::ImageFormat::Rgba8 ? ".rgba" : "." + args.viewsFormat;
    fs::create_directories(args.viewsOut);
  }

  // Ctrl-C cancels the render on the server instead of leaving it running for nobody.
  struct sigaction action {};
  action.sa_handler = onInterrupt;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  int views = 0;
  int received = 0;
  std::vector<std::string> written;
  const Progress progress(!args.quiet);
  const auto onReply = [&](const protocol::DecodedReply& reply) {
    if (const auto* accepted = replyAs<protocol::AcceptedReply>(reply)) {
      views = accepted->views;
    } else if (const auto* slice = replyAs<protocol::SliceReply>(reply)) {
      if (slice->view != received) {
        throw Error("slice " + std::to_string(slice->view) + " arrived, expected " +
                    std::to_string(received));
      }
      char name[32];
      std::snprintf(name, sizeof name, "view_%03d", slice->view);
      const fs::path path = fs::path(args.viewsOut) / (name + viewsExtension);
      writeFileAtomic(path, reply.payload);
      written.push_back(path.string());
      progress.update(++received, views);
    } else if (const auto* quilt = replyAs<protocol::QuiltReply>(reply)) {
      QuiltLayout layout = makeQuiltLayout(views, size.x, size.y, {quilt->cols, quilt->rows});
      layout.aspect = quilt->aspect;
      const fs::path path = withQuiltSuffix(quiltPath, layout);
      writeFileAtomic(path, reply.payload);
      writeFileAtomic(quiltSidecarPath(path), quiltSidecarJson(quiltMetadata(layout)));
      written.push_back(path.string());
      received = views;
    } else if (replyAs<protocol::NativeReply>(reply)) {
      writeFileAtomic(nativePath, reply.payload);
      written.push_back(nativePath);
      received = views;
    }
  };
  const protocol::DecodedReply final = connection.stream(
      request, onReply, std::chrono::milliseconds(static_cast<long>(args.timeoutS * 1000)),
      &interrupted);
  if (const auto* error = replyAs<protocol::ErrorReply>(final)) {
    reportError(final);
    if (!written.empty()) std::fprintf(stderr, "kept %zu files already written\n", written.size());
    return interrupted && error->error.code == protocol::ErrorCode::Cancelled ? kExitCancelled
                                                                              : kExitServerError;
  }
  const protocol::DoneReply& done = expect<protocol::DoneReply>(final);
  std::printf("rendered %d views of %dx%d with %s in %.2f ms on the server\n", done.views, size.x,
              size.y, args.pipeline.c_str(), done.frameMs);
  if (!quiltPath.empty() || calibration) {
    std::printf("wrote %s\n", written.empty() ? "nothing" : written.front().c_str());
  } else {
    std::printf("wrote %zu views to %s\n", written.size(), args.viewsOut.c_str());
  }
  return 0;
}

int ping(Connection& connection, const std::string& endpoint) {
  const protocol::DecodedReply reply = connection.call(protocol::PingRequest{});
  if (const int code = reportError(reply)) return code;
  const auto& pong = expect<protocol::PongReply>(reply);
  std::printf("pong from %s: epivold %s on %s, up %.1f s\n", endpoint.c_str(), pong.version.c_str(),
              pong.glRenderer.c_str(), pong.uptimeS);
  return 0;
}

int list(Connection& connection) {
  const protocol::DecodedReply reply = connection.call(protocol::ListScenesRequest{});
  if (const int code = reportError(reply)) return code;
  const auto& scenes = expect<protocol::ScenesReply>(reply).scenes;
  if (scenes.empty()) std::printf("no scenes loaded\n");
  for (const protocol::SceneInfo& scene : scenes) {
    std::printf("%s\t%llu triangles\t%llu GPU bytes\n", scene.name.c_str(),
                static_cast<unsigned long long>(scene.triangles),
                static_cast<unsigned long long>(scene.gpuBytes));
  }
  return 0;
}

int stats(Connection& connection) {
  const protocol::DecodedReply reply = connection.call(protocol::StatsRequest{});
  if (const int code = reportError(reply)) return code;
  const auto& s = expect<protocol::StatsReply>(reply);
  std::printf(
      "queue_depth %llu\nactive %llu\nscenes %llu\nserved %llu\nerrors %llu\n"
      "uptime_s %.1f\n",
      static_cast<unsigned long long>(s.queueDepth), static_cast<unsigned long long>(s.active),
      static_cast<unsigned long long>(s.scenes), static_cast<unsigned long long>(s.served),
      static_cast<unsigned long long>(s.errors), s.uptimeS);
  return 0;
}

int unload(Connection& connection, const std::string& name) {
  const protocol::DecodedReply reply = connection.call(protocol::UnloadSceneRequest{name});
  if (const int code = reportError(reply)) return code;
  expect<protocol::SceneUnloadedReply>(reply);
  std::printf("unloaded %s\n", name.c_str());
  return 0;
}

}  // namespace
}  // namespace epivol::client

int main(int argc, char** argv) {
  using namespace epivol;
  using namespace epivol::client;
  CLI::App app{"epivol-client: talk to epivold (ping, load and render scenes, stats)"};
  app.require_subcommand(1);
  ConnectionOptions options;
  std::string serverKeyArg, clientKeyPath, logLevel = "warn";
  double timeoutS = 5;
  app.add_option("--server", options.endpoint, "epivold endpoint (default tcp://127.0.0.1:7878)");
  app.add_option("--server-key", serverKeyArg,
                 "The server's CURVE public key: Z85 text or a .pub file; turns on CURVE");
  app.add_option("--client-key", clientKeyPath,
                 "This client's key pair (a .key file from keygen); its public key must be on "
                 "the server's --allow list");
  app.add_option("--timeout", timeoutS, "Seconds to wait for a reply before retrying (default 5)");
  int retries = 2;
  app.add_option("--retries", retries,
                 "Times a request is sent again after a timeout, on a fresh socket (default 2; "
                 "a render only until the server accepts it)")
      ->check(CLI::Range(0, 100));
  app.add_option("--log-level", logLevel, "trace, debug, info, warn (default), error");

  std::string keygenPrefix;
  bool keygenForce = false;
  auto* keygenCmd =
      app.add_subcommand("keygen", "Make a CURVE key pair: PREFIX.key and PREFIX.pub");
  keygenCmd->add_option("--out", keygenPrefix, "File name prefix")->required();
  keygenCmd->add_flag("--force", keygenForce, "Overwrite existing key files");

  auto* pingCmd = app.add_subcommand("ping", "Check that the server answers");
  auto* listCmd = app.add_subcommand("list", "List the resident scenes");
  auto* statsCmd = app.add_subcommand("stats", "Print the server's counters");

  LoadArgs loadArgs;
  auto* loadCmd = app.add_subcommand("load", "Load a scene and keep it resident");
  loadCmd->add_option("--name", loadArgs.name,
                      "Name for later requests (default: from the source)");
  auto* builtinOpt =
      loadCmd->add_option("--builtin", loadArgs.builtin, "A procedural scene: atrium or cube");
  loadCmd->add_option("--detail", loadArgs.detail, "Detail of a builtin scene (atrium 0..4)")
      ->needs(builtinOpt);
  auto* pathOpt = loadCmd->add_option("--path", loadArgs.path,
                                      "A .gltf/.glb path under the server's --scene-root");
  auto* glbOpt = loadCmd->add_option("--glb", loadArgs.glb, "A local .glb file to upload")
                     ->check(CLI::ExistingFile);
  builtinOpt->excludes(pathOpt)->excludes(glbOpt);
  pathOpt->excludes(glbOpt);

  std::string unloadName;
  auto* unloadCmd = app.add_subcommand("unload", "Release a resident scene");
  unloadCmd->add_option("--name", unloadName, "The scene's name")->required();

  RenderArgs renderArgs;
  auto* renderCmd = app.add_subcommand(
      "render", "Render a camera rail of a loaded scene to a quilt or view files; Ctrl-C cancels");
  renderCmd->add_option("--scene", renderArgs.scene, "Name of a loaded scene")->required();
  renderCmd->add_option("--pipeline", renderArgs.pipeline,
                        "dual (default), center, deferred, multiview");
  cli::addRailFlags(*renderCmd, renderArgs.rail);
  cli::addViewFlags(*renderCmd, renderArgs.view);
  cli::addRenderFlags(*renderCmd, renderArgs.render);
  renderCmd->add_option("--quilt", renderArgs.quilt,
                        "Quilt file, .png or .exr; _qs{C}x{R}a{aspect} is appended when absent "
                        "(default out/client/<scene>.png when no other output is given)");
  renderCmd->add_option("--views-out", renderArgs.viewsOut,
                        "Folder for view_000.png ... (view 0 leftmost)");
  renderCmd->add_option("--views-format", renderArgs.viewsFormat,
                        "Format of the view files: png (default), exr, rgba8 (raw, .rgba)");
  renderCmd->add_option("--render-timeout", renderArgs.timeoutS,
                        "Seconds without a message during a render before giving up (default 120)");
  renderCmd->add_flag("--quiet", renderArgs.quiet, "No progress line");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("epivol-client"));
  spdlog::set_level(spdlog::level::from_str(logLevel));
  try {
    if (keygenCmd->parsed()) return keygen(keygenPrefix, keygenForce);
    if (serverKeyArg.empty() != clientKeyPath.empty()) {
      throw Error("--server-key and --client-key go together (CURVE needs both)");
    }
    if (!serverKeyArg.empty()) {
      if (!zmq_has("curve")) throw Error("this libzmq was built without CURVE support");
      options.curve = CurveKeys{serverKey(serverKeyArg), clientKeys(clientKeyPath)};
    }
    if (!(timeoutS > 0)) throw Error("--timeout must be positive");
    options.timeout = std::chrono::milliseconds(static_cast<long>(timeoutS * 1000));
    options.attempts = retries + 1;
    Connection connection(options);
    if (pingCmd->parsed()) return ping(connection, options.endpoint);
    if (listCmd->parsed()) return list(connection);
    if (statsCmd->parsed()) return stats(connection);
    if (loadCmd->parsed()) return load(connection, loadArgs);
    if (unloadCmd->parsed()) return unload(connection, unloadName);
    return render(connection, renderArgs);
  } catch (const ConnectionError& e) {
    std::fprintf(stderr, "epivol-client: %s\n", e.what());
    return kExitNoAnswer;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epivol-client: %s\n", e.what());
    return kExitServerError;
  }
}
