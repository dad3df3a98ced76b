#pragma once
// A request that fails with a protocol error code. Thrown by the pieces that run a request and
// caught once by whoever sends its final reply, so the code chosen where the problem is found is
// the code the client gets.
#include <stdexcept>
#include <string>
#include <utility>

#include "epivol/protocol/Errors.h"

namespace epivol::server {

class RequestError : public std::runtime_error {
 public:
  RequestError(protocol::ErrorCode code, std::string message)
      : RequestError(protocol::makeError(code, std::move(message))) {}
  explicit RequestError(protocol::ErrorInfo info)
      : std::runtime_error(info.message), info_(std::move(info)) {}
  const protocol::ErrorInfo& info() const { return info_; }

 private:
  protocol::ErrorInfo info_;
};

}  // namespace epivol::server
