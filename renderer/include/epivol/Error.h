#pragma once
// One exception type for every user-facing failure in the renderer library: bad scene files,
// bad rail parameters, a GL context that lacks what we need. The message names the problem
// (and the file, where there is one) so callers can print it as is. The kind says whose fault
// it is, so a daemon can answer a caller's mistake as such rather than as its own failure.
#include <stdexcept>
#include <string>

namespace epivol {

enum class ErrorKind {
  Failure,   // the renderer or the GPU failed (a bug, a lost context, a broken driver)
  BadInput,  // the caller asked for something invalid (a size of 0, a grid that cannot hold it)
  TooLarge,  // valid, but beyond what this context or the memory model allows
};

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message, ErrorKind kind = ErrorKind::Failure)
      : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const { return kind_; }

 private:
  ErrorKind kind_;
};

}  // namespace epivol
