#include "RequestLog.h"

#include <spdlog/spdlog.h>

namespace epivol::server {

std::string peerName(std::string_view identity) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (const char c : identity) {
    const auto byte = static_cast<unsigned char>(c);
    out += kHex[byte >> 4];
    out += kHex[byte & 15];
  }
  return out;
}

void logRequest(std::string_view type, const std::optional<std::string>& id, std::string_view peer,
                std::chrono::steady_clock::time_point received, const protocol::ErrorInfo* error,
                std::string_view detail) {
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - received)
          .count();
  const std::string idText = id ? "\"" + *id + "\"" : "null";
  const std::string peerText = peerName(peer);
  const std::string_view sep = detail.empty() ? "" : " ";
  if (!error) {
    spdlog::info("{} id={} client={} {:.1f} ms ok{}{}", type, idText, peerText, ms, sep, detail);
    return;
  }
  const auto level =
      error->code == protocol::ErrorCode::Internal ? spdlog::level::err : spdlog::level::warn;
  spdlog::log(level, "{} id={} client={} {:.1f} ms {}: {}{}{}", type, idText, peerText, ms,
              protocol::errorCodeName(error->code), error->message, sep, detail);
}

}  // namespace epivol::server
