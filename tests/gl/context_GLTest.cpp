// The context pins llvmpipe's threads one per CPU (gl::pinnedPlacement): with two CPUs or more,
// each of its rasterizer's threads ("llvmpipe-N") may run on one CPU only, and the report counts
// them with its compute pool's. Elsewhere (a GPU, one CPU) nothing is pinned.
#include <gtest/gtest.h>

#include <sched.h>

#include <string>

#include "epivol/Renderer.h"
#include "gl/Context.h"

using namespace epivol;

namespace {

int allowedCpus(int tid) {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(tid, sizeof set, &set) != 0) return -1;
  return CPU_COUNT(&set);
}

}  // namespace

TEST(Context, LlvmpipesThreadsArePinnedOnePerCpu) {
  Renderer renderer(Renderer::Options{.debugOutput = true});
  const ContextInfo& info = renderer.info();
  if (info.renderer.rfind("llvmpipe", 0) != 0 || allowedCpus(0) < 2) {
    EXPECT_EQ(info.pinnedThreads, 0);
    GTEST_SKIP() << "pinning applies to llvmpipe with two CPUs or more: " << info.renderer;
  }
  int rasterizer = 0;
  for (const gl::TaskThread& t : gl::processThreads()) {
    if (t.name.rfind("llvmpipe-", 0) != 0) continue;
    ++rasterizer;
    EXPECT_EQ(allowedCpus(t.tid), 1) << t.name;
  }
  EXPECT_GE(rasterizer, 2);
  // Its rasterizer's threads and its compute pool's, as many of each.
  EXPECT_EQ(info.pinnedThreads, 2 * rasterizer);
}
