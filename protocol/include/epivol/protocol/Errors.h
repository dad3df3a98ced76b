#pragma once
// The one error table of the wire protocol. The decoder, the server and the client all report
// failures as an ErrorInfo whose code comes from here, so a code's name, its default retry advice
// and its description are written once and logs, replies and tests cannot drift apart.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace epivol::protocol {

enum class ErrorCode {
  BadRequest,          // malformed message or invalid field; the message names the field
  UnsupportedVersion,  // frame 0 is "EPV" + another digit
  NotFound,            // unknown scene, scene file or cancel target
  Forbidden,           // path outside the scene root, or an operation not allowed
  TooLarge,            // a size over a limit; the message says "needed X, limit Y"
  Busy,                // request queue full
  Cancelled,           // ended by a cancel request
  ShuttingDown,        // the server is stopping
  Internal,            // the server failed (bug, GPU failure)
  DuplicateId,         // the id is in use by a request in flight; sent with id null and the
                       // offending id in duplicate_id, so it cannot end the running request
};

struct ErrorEntry {
  ErrorCode code;
  std::string_view name;         // stable wire string, e.g. "BAD_REQUEST"
  bool retryable;                // default advice: may the same request succeed if sent later?
  std::string_view description;  // one line for logs and documentation
};

struct ErrorInfo {
  ErrorCode code = ErrorCode::Internal;
  std::string message;
  bool retryable = false;
  // DUPLICATE_ID only: the id the refused request carried (the reply's own id is null).
  std::optional<std::string> duplicateId;
  bool operator==(const ErrorInfo&) const = default;
};

// Every code once, in enum order.
std::span<const ErrorEntry> errorTable();
const ErrorEntry& errorEntry(ErrorCode code);
std::string_view errorCodeName(ErrorCode code);
std::optional<ErrorCode> parseErrorCode(std::string_view name);

// An ErrorInfo with the table's default retryable flag.
ErrorInfo makeError(ErrorCode code, std::string message);
// TOO_LARGE in the one format clients and tests rely on:
// "<what> too large: needed <needed> <unit>, limit <limit> <unit>".
ErrorInfo tooLargeError(std::string_view what, std::uint64_t needed, std::uint64_t limit,
                        std::string_view unit);

}  // namespace epivol::protocol
