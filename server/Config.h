#pragma once
// epivold's configuration: the command line, its defaults, and every check that can be made
// before a thread starts (an unsafe bind, a missing key file, a scene root that does not exist).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "epivol/protocol/Codec.h"
#include "epivol/protocol/CurveKeys.h"

namespace epivol::server {

// ZMTP heartbeats on the ROUTER: a client that sends nothing for kHeartbeatTimeout after a
// heartbeat is dropped even when its TCP connection never closes (a pulled cable, a suspended
// laptop). The timeout is long because a live client that stops reading looks the same from
// here (our heartbeat waits behind the replies it does not read): its work is not blocked
// meanwhile (see OutputStage), it only keeps its bounded reply queue. A closed connection is
// noticed at once. TCP keepalive probes (see Server.cpp) find dead peers of idle connections.
inline constexpr std::chrono::milliseconds kHeartbeatInterval{1000};
inline constexpr std::chrono::milliseconds kHeartbeatTimeout{120000};

// Encoded reply bytes all clients together may have waiting between the encoder and ZeroMQ
// (each client's share is --client-window); a slice or quilt that does not fit ends its
// request (see SendWindow).
inline constexpr std::uint64_t kSendWindowTotalBytes = 512ull << 20;

// ZAP domain of the ROUTER when CURVE is on; the ZAP handler admits nothing else.
inline constexpr std::string_view kZapDomain = "epivol";

struct CurveConfig {
  protocol::CurveKeyPair server;            // from --curve-secret
  std::vector<std::string> allowedClients;  // from --allow, Z85
};

struct Config {
  std::vector<std::string> endpoints{"tcp://127.0.0.1:7878"};
  std::optional<std::filesystem::path> sceneRoot;  // canonical; none: loads by path are refused
  std::uint64_t gpuBudgetBytes = 4ull << 30;   // resident scenes; and one render's frame
  std::uint64_t hostBudgetBytes = 4ull << 30;  // one render's readback and encoding buffers
  std::uint64_t clientWindowBytes = 64ull << 20;  // replies one client may leave unread
  std::size_t maxQueue = 16;  // requests waiting, the running one excluded
  protocol::Limits limits;    // views, pixels, upload bytes
  std::uint64_t maxMessageBytes = protocol::kMaxFrameBytes;  // per frame (ZMQ_MAXMSGSIZE)
  std::optional<CurveConfig> curve;
  std::string logLevel = "info";
  std::chrono::milliseconds shutdownTimeout{5000};
};

// Parses the command line into `config`. Returns the exit code when the program should stop
// now (0 after --help, non-zero for a bad flag, printed), or nothing to carry on.
std::optional<int> parseCommandLine(int argc, char** argv, Config& config);

// Whether an endpoint only accepts connections from this machine: ipc://, inproc://, and tcp://
// on 127.0.0.0/8, ::1 or localhost. Anything else (tcp://*, 0.0.0.0, a NIC address, an
// interface name, other transports) counts as reachable from outside.
bool isLoopbackEndpoint(std::string_view endpoint);

}  // namespace epivol::server
