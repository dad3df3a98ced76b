#pragma once
// One exception type for every user-facing failure in the renderer library: bad scene files,
// bad rail parameters, a GL context that lacks what we need. The message names the problem
// (and the file, where there is one) so callers can print it as is.
#include <stdexcept>
#include <string>

namespace epivol {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace epivol
