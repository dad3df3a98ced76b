#pragma once
// After every GL test process (each ctest entry runs one test), the renderer must have raised no
// GL error: KHR_debug errors and glGetError flags both count. Registered once per test file with
// EPIVOL_EXPECT_NO_GL_ERRORS(renderer), where renderer() returns the file's shared Renderer.
#include <gtest/gtest.h>

#include "epivol/Renderer.h"

namespace epivol::test {

class NoGlErrors : public ::testing::Environment {
 public:
  explicit NoGlErrors(epivol::Renderer& (*renderer)()) : renderer_(renderer) {}
  void TearDown() override { EXPECT_EQ(renderer_().glErrors(), 0u) << "GL errors were raised"; }

 private:
  epivol::Renderer& (*renderer_)();
};

}  // namespace epivol::test

#define EPIVOL_EXPECT_NO_GL_ERRORS(renderer)                                 \
  [[maybe_unused]] static ::testing::Environment* const epivolNoGlErrors = \
      ::testing::AddGlobalTestEnvironment(new ::epivol::test::NoGlErrors(&renderer))
