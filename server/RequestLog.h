#pragma once
// One log line per request, written by whoever sends its final reply: its type, id, client,
// time from arrival to final reply, and outcome. Successes are info, client mistakes warn and
// server failures (INTERNAL) error, so --log-level warn shows exactly the requests that failed.
#include <chrono>
#include <optional>
#include <string>
#include <string_view>

#include "epivol/protocol/Errors.h"

namespace epivol::server {

// A short printable form of a ROUTER identity (hex), the same in every line about that client.
std::string peerName(std::string_view identity);

void logRequest(std::string_view type, const std::optional<std::string>& id, std::string_view peer,
                std::chrono::steady_clock::time_point received, const protocol::ErrorInfo* error,
                std::string_view detail = {});

}  // namespace epivol::server
