#include "epivol/protocol/Errors.h"

#include <array>
#include <stdexcept>

namespace epivol::protocol {
namespace {

// In enum order, so errorEntry() is an index; a unit test checks order and completeness.
constexpr std::array<ErrorEntry, 10> kTable{{
    {ErrorCode::BadRequest, "BAD_REQUEST", false,
     "the message is malformed or a field is invalid; the message names the field"},
    {ErrorCode::UnsupportedVersion, "UNSUPPORTED_VERSION", false,
     "frame 0 names a protocol version this peer does not speak"},
    {ErrorCode::NotFound, "NOT_FOUND", false,
     "the named scene, scene file or cancel target does not exist"},
    {ErrorCode::Forbidden, "FORBIDDEN", false,
     "the path leaves the scene root, or the operation is not allowed"},
    {ErrorCode::TooLarge, "TOO_LARGE", false,
     "a size exceeds a limit; the message says needed versus limit"},
    {ErrorCode::Busy, "BUSY", true, "the request queue is full; retry later"},
    {ErrorCode::Cancelled, "CANCELLED", false, "the request was ended by a cancel request"},
    {ErrorCode::ShuttingDown, "SHUTTING_DOWN", true,
     "the server is stopping; retry once it is back"},
    {ErrorCode::Internal, "INTERNAL", false,
     "the server failed (a bug or a GPU failure); the message says what"},
    {ErrorCode::DuplicateId, "DUPLICATE_ID", false,
     "the request reused the id of a request of this connection still in flight; it was not "
     "run; the reply's id is null and duplicate_id names the id"},
}};

}  // namespace

std::span<const ErrorEntry> errorTable() { return kTable; }

const ErrorEntry& errorEntry(ErrorCode code) {
  const auto index = static_cast<std::size_t>(code);
  if (index >= kTable.size()) {
    throw std::invalid_argument("errorEntry: ErrorCode " + std::to_string(index) +
                                " is not in the table");
  }
  return kTable[index];
}

std::string_view errorCodeName(ErrorCode code) { return errorEntry(code).name; }

std::optional<ErrorCode> parseErrorCode(std::string_view name) {
  for (const ErrorEntry& entry : kTable) {
    if (entry.name == name) return entry.code;
  }
  return std::nullopt;
}

ErrorInfo makeError(ErrorCode code, std::string message) {
  return {code, std::move(message), errorEntry(code).retryable};
}

ErrorInfo tooLargeError(std::string_view what, std::uint64_t needed, std::uint64_t limit,
                        std::string_view unit) {
  std::string message(what);
  message += " too large: needed " + std::to_string(needed) + " " + std::string(unit) +
             ", limit " + std::to_string(limit) + " " + std::string(unit);
  return makeError(ErrorCode::TooLarge, std::move(message));
}

}  // namespace epivol::protocol
