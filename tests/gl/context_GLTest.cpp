// The context pins llvmpipe's threads one per CPU (gl::pinnedPlacement): with two CPUs or more,
// each of its rasterizer's threads ("llvmpipe-N") may run on one CPU only, and the report counts
// them with its compute pool's. Elsewhere (a GPU, one CPU) nothing is pinned.
#include <gtest/gtest.h>

#include <dirent.h>
#include <sched.h>

#include <fstream>
#include <string>

#include "epivol/Renderer.h"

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
  DIR* dir = opendir("/proc/self/task");
  ASSERT_NE(dir, nullptr);
  while (const dirent* e = readdir(dir)) {
    if (e->d_name[0] == '.') continue;
    std::ifstream comm(std::string("/proc/self/task/") + e->d_name + "/comm");
    std::string name;
    std::getline(comm, name);
    if (name.rfind("llvmpipe-", 0) != 0) continue;
    ++rasterizer;
    EXPECT_EQ(allowedCpus(std::atoi(e->d_name)), 1) << name;
  }
  closedir(dir);
  EXPECT_GE(rasterizer, 2);
  // Its rasterizer's threads and its compute pool's, as many of each.
  EXPECT_EQ(info.pinnedThreads, 2 * rasterizer);
}
