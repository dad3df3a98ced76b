#pragma once
// Support for the end-to-end tests: starts the real epivold as a child process, talks EPV1 to it
// over ZeroMQ as any client would (through epivol_protocol, never through server code), and runs
// epivol-client. Every wait is bounded, so a hang fails the test instead of blocking CI; helpers
// report failures by throwing, which GoogleTest turns into a failed test with the message.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <variant>
#include <vector>
#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "epivol/protocol/Codec.h"

namespace epivol::e2e {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using protocol::ErrorCode;

// Replies on llvmpipe with tiny renders come within a second; this only bounds a hang.
inline constexpr std::chrono::milliseconds kReplyTimeout = 20s;

// EPIVOL_E2E_BIN_DIR runs the tests against another build's epivold and epivol-client (e.g.
// main's, for a figure before a change).
inline fs::path binDir() {
  const char* other = std::getenv("EPIVOL_E2E_BIN_DIR");
  return other && *other ? fs::path(other) : fs::path(EPIVOL_BIN_DIR);
}

inline std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

inline void writeText(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// A fresh folder under /tmp (short, so ipc:// paths stay under the 107-byte limit).
class TempDir {
 public:
  TempDir() {
    std::string pattern = "/tmp/epivol-e2e-XXXXXX";
    if (!mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// A child process with stdout and stderr in `output`; killed and reaped if still running when
// destroyed. `environment` entries ("NAME=value") are added to this process's environment.
class Process {
 public:
  Process(const std::vector<std::string>& argv, const fs::path& output,
          const std::vector<std::string>& environment = {}) {
    // Everything the child needs is built before fork: the test process has ZeroMQ threads, and
    // a forked child of a threaded process should only make async-signal-safe calls.
    std::vector<char*> args;
    for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
    args.push_back(nullptr);
    std::vector<char*> env;
    for (char** entry = environ; *entry; ++entry) env.push_back(*entry);
    for (const std::string& entry : environment) env.push_back(const_cast<char*>(entry.c_str()));
    env.push_back(nullptr);
    const std::string outputPath = output.string();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      const int fd = open(outputPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      execve(args[0], args.data(), env.data());
      _exit(127);
    }
  }
  ~Process() {
    if (!status_) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  void signal(int sig) const { ::kill(pid_, sig); }

  // The exit code (128 + signal when killed by one), or nothing if it still runs after timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (!status_) {
      int raw = 0;
      const pid_t done = waitpid(pid_, &raw, WNOHANG);
      if (done == pid_) {
        status_ = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
      } else if (Clock::now() >= deadline) {
        return std::nullopt;
      } else {
        std::this_thread::sleep_for(10ms);
      }
    }
    return status_;
  }
  bool running() { return !wait(0ms); }

 private:
  pid_t pid_ = -1;
  std::optional<int> status_;
};

struct CommandResult {
  int exitCode = -1;
  std::string output;  // stdout and stderr together
};

inline CommandResult runCommand(const std::vector<std::string>& argv,
                                std::chrono::milliseconds timeout = 60s) {
  TempDir dir;
  Process process(argv, dir.path() / "output");
  const std::optional<int> code = process.wait(timeout);
  if (!code) throw std::runtime_error(argv[0] + " did not finish within the timeout");
  return {*code, readText(dir.path() / "output")};
}

inline zmq::context_t& context() {
  static zmq::context_t instance;
  return instance;
}

struct ClientKeys {
  std::string serverPublic, publicKey, secretKey;  // Z85
};

// One DEALER connection speaking EPV1.
class Client {
 public:
  explicit Client(const std::string& endpoint, const ClientKeys* keys = nullptr)
      : socket_(context(), zmq::socket_type::dealer) {
    socket_.set(zmq::sockopt::linger, 0);
    if (keys) {
      socket_.set(zmq::sockopt::curve_serverkey, keys->serverPublic);
      socket_.set(zmq::sockopt::curve_publickey, keys->publicKey);
      socket_.set(zmq::sockopt::curve_secretkey, keys->secretKey);
    }
    socket_.connect(endpoint);
  }

  void sendFrames(const protocol::Frames& frames) {
    for (std::size_t i = 0; i < frames.size(); ++i) {
      socket_.send(zmq::buffer(frames[i]),
                   i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
  }
  // Raw frames from text, for malformed input.
  void sendText(const std::vector<std::string>& frames) {
    protocol::Frames raw;
    for (const std::string& frame : frames) raw.emplace_back(frame.begin(), frame.end());
    sendFrames(raw);
  }
  void send(const std::string& id, const protocol::Request& request,
            std::span<const std::uint8_t> payload = {}) {
    sendFrames(protocol::encodeRequest(id, request, payload));
  }

  std::optional<protocol::DecodedReply> tryReceive(std::chrono::milliseconds timeout) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, timeout) == 0) return std::nullopt;
    std::vector<zmq::message_t> parts;
    if (!zmq::recv_multipart(socket_, std::back_inserter(parts))) return std::nullopt;
    protocol::Frames frames;
    for (const zmq::message_t& part : parts) {
      frames.emplace_back(part.data<std::uint8_t>(), part.data<std::uint8_t>() + part.size());
    }
    protocol::DecodedReply reply = protocol::decodeReply(frames);
    if (!reply.ok()) throw std::runtime_error("undecodable reply: " + reply.error.message);
    return reply;
  }
  protocol::DecodedReply receive(std::chrono::milliseconds timeout = kReplyTimeout) {
    auto reply = tryReceive(timeout);
    if (!reply) throw std::runtime_error("no reply within the timeout");
    return std::move(*reply);
  }
  // A request whose only reply is final.
  protocol::DecodedReply call(const std::string& id, const protocol::Request& request,
                              std::span<const std::uint8_t> payload = {}) {
    send(id, request, payload);
    protocol::DecodedReply reply = receive();
    if (reply.id != id) throw std::runtime_error("reply for id " + reply.id.value_or("null"));
    return reply;
  }

  zmq::socket_t& socket() { return socket_; }

 private:
  zmq::socket_t socket_;
};

template <class T>
const T& as(const protocol::DecodedReply& reply) {
  if (const T* typed = std::get_if<T>(&*reply.message)) return *typed;
  std::string what = "expected " + std::string(T::kType) + ", got " +
                     std::string(protocol::messageType(*reply.message));
  if (const auto* error = std::get_if<protocol::ErrorReply>(&*reply.message)) {
    what +=
        " " + std::string(protocol::errorCodeName(error->error.code)) + ": " + error->error.message;
  }
  throw std::runtime_error(what);
}

inline const protocol::ErrorInfo& errorOf(const protocol::DecodedReply& reply) {
  return as<protocol::ErrorReply>(reply).error;
}

// Everything one render sent, up to its final reply.
struct RenderResult {
  std::optional<protocol::AcceptedReply> accepted;
  std::vector<std::pair<protocol::SliceReply, protocol::Payload>> slices;
  std::optional<std::pair<protocol::QuiltReply, protocol::Payload>> quilt;
  std::optional<std::pair<protocol::NativeReply, protocol::Payload>> native;
  protocol::DecodedReply final;
  const protocol::ErrorInfo* error() const {
    const auto* reply = std::get_if<protocol::ErrorReply>(&*final.message);
    return reply ? &reply->error : nullptr;
  }
};

// Collects the replies of render `id`; every message on the connection must belong to it.
inline RenderResult collectRender(Client& client, const std::string& id,
                                  std::chrono::milliseconds timeout = kReplyTimeout) {
  RenderResult result;
  while (true) {
    protocol::DecodedReply reply = client.receive(timeout);
    if (reply.id != id)
      throw std::runtime_error("unexpected reply for id " + reply.id.value_or("null"));
    if (const auto* accepted = std::get_if<protocol::AcceptedReply>(&*reply.message)) {
      result.accepted = *accepted;
    } else if (const auto* slice = std::get_if<protocol::SliceReply>(&*reply.message)) {
      result.slices.emplace_back(*slice, std::move(reply.payload));
    } else if (const auto* quilt = std::get_if<protocol::QuiltReply>(&*reply.message)) {
      result.quilt.emplace(*quilt, std::move(reply.payload));
    } else if (const auto* native = std::get_if<protocol::NativeReply>(&*reply.message)) {
      result.native.emplace(*native, std::move(reply.payload));
    } else {
      result.final = std::move(reply);
      return result;
    }
  }
}

// Final replies of several requests in flight on one connection, by id, and how many non-final
// replies (accepted, slices, quilts) each got before it; in arrival order.
struct Finals {
  std::map<std::string, protocol::DecodedReply> replies;
  std::map<std::string, int> progress;
  std::vector<std::string> order;  // ids as their final replies arrived
  const protocol::ErrorInfo* error(const std::string& id) const {
    const auto* reply = std::get_if<protocol::ErrorReply>(&*replies.at(id).message);
    return reply ? &reply->error : nullptr;
  }
};

inline Finals collectFinals(Client& client, const std::set<std::string>& ids,
                            std::chrono::milliseconds timeout = kReplyTimeout) {
  Finals finals;
  while (finals.replies.size() < ids.size()) {
    protocol::DecodedReply reply = client.receive(timeout);
    const std::string id = reply.id.value_or("null");
    if (!ids.contains(id)) throw std::runtime_error("unexpected reply for id " + id);
    if (finals.replies.contains(id)) throw std::runtime_error("a second final reply for " + id);
    if (!protocol::isFinal(*reply.message)) {
      ++finals.progress[id];
      continue;
    }
    finals.order.push_back(id);
    finals.replies.emplace(id, std::move(reply));
  }
  return finals;
}

// Polls stats until `done` holds for them (throws after `timeout`).
template <class Done>
protocol::StatsReply waitForStats(Client& client, Done&& done,
                                  std::chrono::milliseconds timeout = 10s) {
  const auto deadline = Clock::now() + timeout;
  for (int attempt = 0;; ++attempt) {
    const protocol::StatsReply stats = as<protocol::StatsReply>(
        client.call("stats-" + std::to_string(attempt), protocol::StatsRequest{}));
    if (done(stats)) return stats;
    if (Clock::now() > deadline) {
      throw std::runtime_error("stats never reached the expected state: queue_depth " +
                               std::to_string(stats.queueDepth) + ", active " +
                               std::to_string(stats.active));
    }
    std::this_thread::sleep_for(50ms);
  }
}

// A render that keeps the render thread busy, for tests that need work in flight: its frame
// takes about 6 ms per view on llvmpipe (atrium, deferred, 64 x 48), so the default 48 views
// last a few hundred milliseconds, far longer than a message takes to arrive. The scene must be
// loaded as "slow" (slowScene()).
inline protocol::RenderRequest slowRender(int views = 48) {
  protocol::RenderRequest request;
  request.scene = "slow";
  request.width = 64;
  request.height = 48;
  request.pipeline = protocol::Pipeline::Deferred;
  request.rail.views = views;
  request.output.kind = protocol::OutputKind::Slices;
  request.output.format = protocol::ImageFormat::Rgba8;
  return request;
}

// A small render: tiny images keep llvmpipe fast (see DESIGN.md, testing without a GPU).
inline protocol::RenderRequest tinyRender(
    const std::string& scene, int views = 4,
    protocol::OutputKind kind = protocol::OutputKind::Slices,
    protocol::ImageFormat format = protocol::ImageFormat::Rgba8) {
  protocol::RenderRequest request;
  request.scene = scene;
  request.width = 32;
  request.height = 24;
  request.pipeline = protocol::Pipeline::Center;
  request.rail.views = views;
  request.output.kind = kind;
  request.output.format = format;
  return request;
}

// A minimal valid .glb: one triangle, positions only.
inline std::vector<std::uint8_t> triangleGlb() {
  std::string json =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[{"bufferView":0,)"
      R"("componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],)"
      R"("bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"byteLength":36}]})";
  json.resize((json.size() + 3) / 4 * 4, ' ');
  const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::vector<std::uint8_t> glb;
  const auto put32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) glb.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  };
  put32(0x46546C67);  // "glTF"
  put32(2);
  put32(static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + sizeof positions));
  put32(static_cast<std::uint32_t>(json.size()));
  put32(0x4E4F534A);  // JSON
  glb.insert(glb.end(), json.begin(), json.end());
  put32(sizeof positions);
  put32(0x004E4942);  // BIN
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(positions);
  glb.insert(glb.end(), bytes, bytes + sizeof positions);
  return glb;
}

inline protocol::LoadSceneRequest builtinLoad(const std::string& name, const std::string& builtin,
                                              int detail = 0) {
  return {name, protocol::LoadSceneRequest::Builtin{builtin, detail}};
}

inline protocol::LoadSceneRequest slowScene() { return builtinLoad("slow", "atrium", 0); }

// A running epivold on an ipc:// endpoint (or a loopback tcp port) in a temporary folder, with
// the folder's scenes/ as its scene root and its log in the folder. Stopped at destruction.
class Daemon {
 public:
  struct Options {
    std::vector<std::string> args;  // added to the defaults
    std::string logLevel = "warn";
    bool tcp = false;                       // a free loopback port instead of ipc://
    std::string tcpBindHost = "127.0.0.1";  // what --bind names; clients use 127.0.0.1
    std::string ipcPath;                    // instead of one in the temporary folder
    bool waitReady = true;
    const ClientKeys* keys = nullptr;  // for the readiness ping when CURVE is on
    std::vector<std::string> environment;  // "NAME=value" added to the daemon's environment
  };

  Daemon() : Daemon(Options{}) {}
  explicit Daemon(Options options) {
    fs::create_directories(sceneRoot());
    std::string bind;
    if (options.tcp) {
      const std::string port = std::to_string(freeTcpPort());
      endpoint_ = "tcp://127.0.0.1:" + port;
      bind = "tcp://" + options.tcpBindHost + ":" + port;
    } else {
      endpoint_ = bind =
          "ipc://" +
          (options.ipcPath.empty() ? (dir_.path() / "epivold.sock").string() : options.ipcPath);
    }
    std::vector<std::string> argv = {(binDir() / "epivold").string(),
                                     "--bind",
                                     bind,
                                     "--scene-root",
                                     sceneRoot().string(),
                                     "--log-level",
                                     options.logLevel};
    argv.insert(argv.end(), options.args.begin(), options.args.end());
    process_.emplace(argv, logPath(), options.environment);
    if (options.waitReady) waitReady(options.keys);
  }

  const std::string& endpoint() const { return endpoint_; }
  fs::path sceneRoot() const { return dir_.path() / "scenes"; }
  const fs::path& dir() const { return dir_.path(); }
  fs::path logPath() const { return dir_.path() / "epivold.log"; }
  std::string log() const { return readText(logPath()); }
  // Whether the log comes to hold `text` within `timeout`. The daemon writes a request's line
  // after it sends the final reply, so a client may hold the reply before the line is there.
  bool logShows(const std::string& text, std::chrono::milliseconds timeout = std::chrono::seconds(10)) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (log().find(text) == std::string::npos) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }
  Process& process() { return *process_; }

  // Pings until a pong comes; throws with the daemon's log if it exits or never answers.
  void waitReady(const ClientKeys* keys = nullptr) {
    Client client(endpoint_, keys);
    const auto deadline = Clock::now() + 20s;
    for (int attempt = 0; Clock::now() < deadline; ++attempt) {
      if (!process_->running()) {
        throw std::runtime_error("epivold exited during startup:\n" + log());
      }
      client.send("ready-" + std::to_string(attempt), protocol::PingRequest{});
      if (auto reply = client.tryReceive(500ms)) {
        as<protocol::PongReply>(*reply);
        return;
      }
    }
    throw std::runtime_error("epivold never answered ping:\n" + log());
  }

  // epivol-client with --server set to this daemon, then `args`.
  CommandResult client(const std::vector<std::string>& args,
                       std::chrono::milliseconds timeout = 60s) const {
    std::vector<std::string> argv = {(binDir() / "epivol-client").string(), "--server", endpoint_};
    argv.insert(argv.end(), args.begin(), args.end());
    return runCommand(argv, timeout);
  }

 private:
  // A port the kernel just handed out; another process could take it before epivold binds,
  // which only makes the test fail loudly (bind error in the log).
  static int freeTcpPort() {
    zmq::socket_t probe(context(), zmq::socket_type::router);
    probe.set(zmq::sockopt::linger, 0);
    probe.bind("tcp://127.0.0.1:*");
    const std::string bound = probe.get(zmq::sockopt::last_endpoint);
    return std::stoi(bound.substr(bound.rfind(':') + 1));
  }

  TempDir dir_;
  std::string endpoint_;
  std::optional<Process> process_;
};

}  // namespace epivol::e2e
