#pragma once
// The one Renderer a GL test process shares, and the check after every GL test process (each
// ctest entry runs one test) that it raised no GL error: KHR_debug errors and glGetError flags
// both count. Including this header is enough; tests call renderer().
#include <gtest/gtest.h>

#include "epivol/Renderer.h"

namespace epivol::test {

inline Renderer& renderer() {
  static Renderer r;
  return r;
}

// The same check inside a test, at a point of its own.
inline void expectNoGlError() { EXPECT_EQ(renderer().glErrors(), 0u) << "GL errors were raised"; }

class NoGlErrors : public ::testing::Environment {
 public:
  void TearDown() override { expectNoGlError(); }
};

inline ::testing::Environment* const kNoGlErrors =
    ::testing::AddGlobalTestEnvironment(new NoGlErrors);

}  // namespace epivol::test
