#pragma once
// A headless OpenGL 4.3+ core context: EGL's device platform first (every GPU and Mesa's
// software device), EGL_MESA_platform_surfaceless as the fallback. No window, no surface.
#include <atomic>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "epivol/Renderer.h"
#include "gl/Gl.h"

namespace epivol::gl {

struct Capabilities {
  bool clipControl = false;  // glClipControl: reversed-Z with a [0, 1] depth range
  bool timerQuery = true;
  int maxArrayLayers = 0;
  int maxFramebufferLayers = 0;
  int maxTextureSize = 0;
  std::uint64_t maxStorageBlockBytes = 0;
  std::uint64_t maxTextureBufferTexels = 0;  // GL_MAX_TEXTURE_BUFFER_SIZE
  // SIMD lanes of a software rasterizer that runs shaders on the CPU (llvmpipe), 0 on a GPU.
  int softwareLanes = 0;
  // The threads such a rasterizer runs workgroups on (softwareThreadsOf), 0 on a GPU.
  int softwareThreads = 0;
  bool int64 = false;  // GL_ARB_gpu_shader_int64: 64-bit integers in shaders
};

// The SIMD lanes llvmpipe reports in its renderer string ("llvmpipe (LLVM 15.0.6, 256 bits)":
// 256 / 32 = 8), 0 for any other renderer.
int softwareLanesOf(const std::string& renderer);

// The threads llvmpipe runs draws and dispatches on: LP_NUM_THREADS where set (`lpNumThreads`),
// else the processors online (`processors`), at most its LP_MAX_THREADS (16); at least 1.
int softwareThreadsOf(const char* lpNumThreads, unsigned processors);

// llvmpipe hands each of its `threads` a fixed, contiguous share of a dispatch's workgroups: with
// n = q threads + r, thread t (whichever comes first) runs workgroups t q .. t q + q - 1, and the
// last r go one at a time (lp_cs_tpool.c). Where the work of `items` (rows, in order) changes
// across them, a share of neighbours can cost twice another's while that thread idles. Returns
// the items dealt like cards: the t-th share takes every threads-th of the first q threads items
// from the t-th on, the last r stay last; each share is then a sample of the whole.
std::vector<std::uint32_t> dealtToThreads(const std::vector<std::uint32_t>& items, int threads);

// A thread of this process: its id and name (/proc/self/task/<tid>/comm).
struct TaskThread {
  int tid = 0;
  std::string name;
};
// The threads of this process (Linux: /proc/self/task), by id, with their names.
std::vector<TaskThread> processThreads();

// Where llvmpipe's threads go, one per CPU: of the threads the driver `started` while the display
// was initialised, its rasterizer's ("llvmpipe-0", "llvmpipe-1", ...) in turn over `cpus`, and
// its compute pool's (unnamed: they inherit the name of the thread that initialised the display,
// `creatorName`) in turn over them again; none with
// fewer than two CPUs, and no other thread (the shader cache's, anything else). Unpinned, Linux
// places a dispatch's second worker beside the first when it wakes them, and a dispatch that
// lasts less than a few milliseconds then runs on one CPU: the compute stage's short dispatches
// took the sum of their workgroups' time, not the larger share (docs/BENCHMARKS.md (aj)).
// Returns (tid, cpu) pairs.
std::vector<std::pair<int, int>> pinnedPlacement(const std::vector<TaskThread>& started,
                                                const std::string& creatorName, const std::vector<int>& cpus);

class Context {
 public:
  explicit Context(bool debugOutput);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const ContextInfo& info() const { return info_; }
  const Capabilities& caps() const { return caps_; }
  // GL errors so far: KHR_debug error messages (with debug output on) plus glGetError's flags,
  // which this call drains.
  std::uint64_t errors() const;
  static std::atomic<std::uint64_t> debugErrors;

 private:
  bool tryDisplay(EGLDisplay display, const std::string& platform, std::string& why);
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  ContextInfo info_;
  Capabilities caps_;
};

}  // namespace epivol::gl
