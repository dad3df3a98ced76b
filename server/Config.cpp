#include "Config.h"

#include <arpa/inet.h>
#include <sys/stat.h>
#include <zmq.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "epivol/ImageIO.h"

namespace epivol::server {
namespace {

std::string readText(const std::string& path) {
  const Bytes bytes = readFile(path);
  return {bytes.begin(), bytes.end()};
}

// The server's key pair from --curve-secret, checked to belong together: a .key file whose
// public key was edited would otherwise give clients a key that fails every handshake.
protocol::CurveKeyPair loadServerKeys(const std::string& path) {
  protocol::CurveKeyPair keys = protocol::parseKeyPairFile(readText(path), path);
  char derived[protocol::kCurveKeyChars + 1] = {};
  if (zmq_curve_public(derived, keys.secretKey.c_str()) != 0 || keys.publicKey != derived) {
    throw std::invalid_argument(path + ": public-key does not belong to secret-key");
  }
  // Anybody who can read the secret can impersonate the server (ssh refuses such keys too).
  struct stat info {};
  if (stat(path.c_str(), &info) == 0 && (info.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(info.st_mode & 07777));
    throw std::invalid_argument(path + ": the secret key is readable by other users (mode " +
                                mode + "); chmod 600 it");
  }
  return keys;
}

void finishConfig(Config& config, const std::string& sceneRoot, const std::string& curveSecret,
                  const std::string& allowFile, bool insecure, double shutdownSeconds) {
  if (!sceneRoot.empty()) config.sceneRoot = std::filesystem::canonical(sceneRoot);
  // libzmq binds a tcp:// host by interface name or address, so "localhost" failed with "No
  // such device"; it is the loopback address the README promises.
  for (std::string& endpoint : config.endpoints) {
    constexpr std::string_view kLocalhost = "tcp://localhost:";
    if (endpoint.starts_with(kLocalhost)) {
      endpoint = "tcp://127.0.0.1:" + endpoint.substr(kLocalhost.size());
    }
  }
  const std::uint64_t maxViews = std::numeric_limits<std::int32_t>::max();
  if (config.limits.maxViews < 1 || config.limits.maxViews > maxViews) {
    throw std::invalid_argument("--max-views must be in 1.." + std::to_string(maxViews));
  }
  if (config.limits.maxVolumePixels < 1) throw std::invalid_argument("--max-pixels must be >= 1");
  if (config.maxQueue < 1) throw std::invalid_argument("--max-queue must be >= 1");
  // A smaller limit would refuse headers the protocol allows.
  if (config.maxMessageBytes < protocol::kMaxHeaderBytes ||
      config.maxMessageBytes >
          static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
    throw std::invalid_argument("--max-message must be at least " +
                                std::to_string(protocol::kMaxHeaderBytes) + " bytes");
  }
  if (!(shutdownSeconds > 0 && shutdownSeconds <= 600)) {
    throw std::invalid_argument("--shutdown-timeout must be in (0, 600] seconds");
  }
  config.shutdownTimeout = std::chrono::milliseconds(static_cast<long>(shutdownSeconds * 1000));

  if (curveSecret.empty() != allowFile.empty()) {
    throw std::invalid_argument(
        "--curve-secret and --allow go together: CURVE admits only the "
        "client keys listed in --allow");
  }
  if (!curveSecret.empty()) {
    if (!zmq_has("curve")) {
      throw std::invalid_argument(
          "this libzmq was built without CURVE support (zmq_has(\"curve\") "
          "is false); --curve-secret cannot work");
    }
    CurveConfig curve{loadServerKeys(curveSecret),
                      protocol::parseKeyList(readText(allowFile), allowFile)};
    if (curve.allowedClients.empty()) {
      throw std::invalid_argument(allowFile + ": lists no client key, so nobody could connect");
    }
    config.curve = std::move(curve);
  }
  for (const std::string& endpoint : config.endpoints) {
    if (!config.curve && !insecure && !isLoopbackEndpoint(endpoint)) {
      throw std::invalid_argument(
          "refusing to bind " + endpoint +
          " without CURVE: it is reachable from other machines "
          "and anyone there could render and load files. Use --curve-secret and --allow, or "
          "--insecure on a network you trust");
    }
  }
}

}  // namespace

std::optional<int> parseCommandLine(int argc, char** argv, Config& config) {
  CLI::App app{
      "epivold: the Epivol render daemon. Keeps scenes resident on the GPU and renders "
      "camera-rail requests (protocol EPV1 over ZeroMQ)."};
  std::vector<std::string> endpoints;
  std::string sceneRoot, curveSecret, allowFile;
  bool insecure = false;
  double shutdownSeconds = 5;
  app.add_option("--bind", endpoints,
                 "ZeroMQ endpoint to listen on; repeat for several (default tcp://127.0.0.1:7878; "
                 "ipc:///path works too)");
  app.add_option("--scene-root", sceneRoot,
                 "The only folder load_scene paths may name (default: loads by path refused)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--gpu-budget", config.gpuBudgetBytes,
                 "GPU bytes for resident scenes (least recently used ones are evicted to fit), "
                 "and for one render's frame (default 4GiB; suffixes KiB, MiB, GiB)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--host-budget", config.hostBudgetBytes,
                 "Host bytes one render may use for readback and encoding; larger requests are "
                 "refused TOO_LARGE before they are accepted (default 4GiB)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--client-window", config.clientWindowBytes,
                 "Encoded reply bytes one client may leave unread beyond ZeroMQ's queue; a render "
                 "that would exceed it ends CANCELLED (default 64MiB)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--max-queue", config.maxQueue,
                 "Requests waiting behind the running one; more are answered BUSY (default 16)");
  app.add_option("--max-views", config.limits.maxViews, "Views per render (default 2048)");
  app.add_option("--max-pixels", config.limits.maxVolumePixels,
                 "Pixels per render: width x height x views, and the quilt's tiles (default 2^30)");
  app.add_option("--max-upload", config.limits.maxPayloadBytes,
                 "Bytes of a .glb sent with load_scene (default 256MiB)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--max-message", config.maxMessageBytes,
                 "Bytes per incoming frame (ZMQ_MAXMSGSIZE); a peer that sends a larger frame is "
                 "disconnected by ZeroMQ (default 16MiB, the protocol's frame size)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--curve-secret", curveSecret,
                 "The server's key pair (a .key file from epivol-client keygen); turns on CURVE")
      ->check(CLI::ExistingFile);
  app.add_option("--allow", allowFile,
                 "Client public keys admitted with CURVE, Z85, one per line, # comments")
      ->check(CLI::ExistingFile);
  app.add_flag("--insecure", insecure,
               "Allow binding a non-loopback address without CURVE (trusted networks only)");
  app.add_option("--log-level", config.logLevel, "trace, debug, info, warn, error (default info)")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  app.add_option("--shutdown-timeout", shutdownSeconds,
                 "Seconds from SIGTERM/SIGINT to exit at most (default 5)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!endpoints.empty()) config.endpoints = std::move(endpoints);
  try {
    finishConfig(config, sceneRoot, curveSecret, allowFile, insecure, shutdownSeconds);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epivold: %s\n", e.what());
    return 2;
  }
  return std::nullopt;
}

bool isLoopbackEndpoint(std::string_view endpoint) {
  if (endpoint.starts_with("ipc://") || endpoint.starts_with("inproc://")) return true;
  constexpr std::string_view kTcp = "tcp://";
  if (!endpoint.starts_with(kTcp)) return false;
  const std::string_view address = endpoint.substr(kTcp.size());
  const auto colon = address.rfind(':');
  if (colon == std::string_view::npos) return false;
  std::string host(address.substr(0, colon));
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  if (host == "localhost") return true;
  in_addr v4{};
  if (inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  return inet_pton(AF_INET6, host.c_str(), &v6) == 1 && IN6_IS_ADDR_LOOPBACK(&v6);
}

}  // namespace epivol::server
