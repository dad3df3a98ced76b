// gl::softwareLanesOf: the SIMD lanes of llvmpipe from its renderer string (the compute
// interpolator sizes its workgroups by it), and none for any other renderer. gl::softwareThreadsOf:
// the threads llvmpipe runs workgroups on (the compute interpolator's quad slots follow them).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "gl/Context.h"

using epivol::gl::softwareLanesOf;
using epivol::gl::softwareThreadsOf;

TEST(SoftwareLanes, LlvmpipeReportsItsVectorWidth) {
  EXPECT_EQ(softwareLanesOf("llvmpipe (LLVM 15.0.6, 256 bits)"), 8);
  EXPECT_EQ(softwareLanesOf("llvmpipe (LLVM 12.0.0, 128 bits)"), 4);
  EXPECT_EQ(softwareLanesOf("llvmpipe (LLVM 17.0.6, 512 bits)"), 16);
}

TEST(SoftwareLanes, OtherRenderersAndOddStringsHaveNone) {
  EXPECT_EQ(softwareLanesOf("NVIDIA H100 80GB HBM3/PCIe/SSE2"), 0);
  EXPECT_EQ(softwareLanesOf("AMD Radeon RX 7900 XTX (radeonsi, navi31, LLVM 15.0.7, DRM 3.54)"), 0);
  EXPECT_EQ(softwareLanesOf("llvmpipe"), 0);
  EXPECT_EQ(softwareLanesOf("llvmpipe (LLVM 15.0.6, bits)"), 0);
  EXPECT_EQ(softwareLanesOf("llvmpipe (LLVM 15.0.6, 100 bits)"), 0);
  EXPECT_EQ(softwareLanesOf("softpipe 256 bits)"), 0);
}

TEST(SoftwareThreads, LpNumThreadsOverridesTheProcessorsWithinLlvmpipesLimits) {
  EXPECT_EQ(softwareThreadsOf(nullptr, 2), 2);
  EXPECT_EQ(softwareThreadsOf("", 6), 6);
  EXPECT_EQ(softwareThreadsOf("3", 2), 3);
  EXPECT_EQ(softwareThreadsOf(nullptr, 64), 16);  // LP_MAX_THREADS
  EXPECT_EQ(softwareThreadsOf("0", 8), 1);        // workgroups run on the calling thread
  EXPECT_EQ(softwareThreadsOf(nullptr, 0), 1);    // the processors unknown
}

// gl::dealtToThreads: rows dealt so that each of llvmpipe's contiguous shares of a dispatch
// (lp_cs_tpool.c) is every threads-th row, the remainder last in order.
TEST(SoftwareThreads, RowsAreDealtSoThatEachThreadsShareSpansTheWhole) {
  using epivol::gl::dealtToThreads;
  const std::vector<std::uint32_t> rows = {10, 11, 12, 13, 14, 15, 16, 17};
  EXPECT_EQ(dealtToThreads(rows, 2), (std::vector<std::uint32_t>{10, 12, 14, 16, 11, 13, 15, 17}));
  EXPECT_EQ(dealtToThreads(rows, 3), (std::vector<std::uint32_t>{10, 13, 11, 14, 12, 15, 16, 17}));
  EXPECT_EQ(dealtToThreads(rows, 1), rows);
  EXPECT_EQ(dealtToThreads(rows, 0), rows);
  EXPECT_EQ(dealtToThreads(rows, 16), rows);  // fewer rows than threads: one each
  EXPECT_TRUE(dealtToThreads({}, 2).empty());
  // Every row once, whatever the counts.
  for (int n = 0; n < 40; ++n)
    for (int t = 1; t <= 5; ++t) {
      std::vector<std::uint32_t> in(static_cast<size_t>(n));
      for (int i = 0; i < n; ++i) in[static_cast<size_t>(i)] = static_cast<std::uint32_t>(3 * i + 1);
      std::vector<std::uint32_t> out = dealtToThreads(in, t);
      std::sort(out.begin(), out.end());
      EXPECT_EQ(out, in) << n << " rows, " << t << " threads";
    }
}

// gl::pinnedPlacement: llvmpipe's rasterizer threads ("llvmpipe-N") and its compute pool's (named
// as the thread that initialised the display) each in turn over the allowed CPUs; no other
// thread, and none with one CPU.
TEST(SoftwareThreads, DriverThreadsArePinnedOnePerCpuAndNoOthers) {
  using epivol::gl::pinnedPlacement;
  using epivol::gl::TaskThread;
  using Placed = std::vector<std::pair<int, int>>;
  const std::vector<TaskThread> started = {{11, "llvmpipe-0"}, {12, "llvmpipe-1"}, {13, "epivold"},
                                           {14, "epivold"},    {15, "epivold:disk$0"}, {16, "ZMQbg/IO/0"}};
  EXPECT_EQ(pinnedPlacement(started, "epivold", {0, 1}), (Placed{{11, 0}, {12, 1}, {13, 0}, {14, 1}}));
  // The CPUs the process may use, whichever they are; more threads than CPUs go round again.
  EXPECT_EQ(pinnedPlacement(started, "epivold", {3}), Placed{});
  EXPECT_EQ(pinnedPlacement(started, "epivold", {2, 5, 7}), (Placed{{11, 2}, {12, 5}, {13, 2}, {14, 5}}));
  const std::vector<TaskThread> many = {{1, "llvmpipe-0"}, {2, "llvmpipe-1"}, {3, "llvmpipe-2"}};
  EXPECT_EQ(pinnedPlacement(many, "x", {0, 1}), (Placed{{1, 0}, {2, 1}, {3, 0}}));
  // The creating thread's name unknown: only the rasterizer's, which llvmpipe names.
  EXPECT_EQ(pinnedPlacement(started, "", {0, 1}), (Placed{{11, 0}, {12, 1}}));
  EXPECT_TRUE(pinnedPlacement({}, "epivold", {0, 1}).empty());
}
