#pragma once
// Environment switches for tests and measurements: each turns a part of the renderer on or off
// where its results are the same either way (or, for the context, where the placement of
// threads is all that changes).
#include <cstdlib>
#include <string>

namespace epivol {

// Whether environment variable `name` is "0": an optimisation on by default turned off
// (EPIVOL_FRONT_ORDER, EPIVOL_LINE_WORDS, EPIVOL_LOCKSTEP, EPIVOL_SAMPLE_CULL, EPIVOL_PIN_THREADS).
inline bool envOff(const char* name) {
  const char* env = std::getenv(name);
  return env && std::string(env) == "0";
}
// Whether environment variable `name` is "1": an optimisation off by default turned on
// (EPIVOL_FRONT_CULL, EPIVOL_REFERENCE_SAMPLE_CULL).
inline bool envOn(const char* name) {
  const char* env = std::getenv(name);
  return env && std::string(env) == "1";
}

}  // namespace epivol
