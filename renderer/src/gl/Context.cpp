#include "gl/Context.h"

#include <dirent.h>
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstdlib>
#include <algorithm>
#include <cctype>
#include <fstream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "core/Switches.h"
#include "epivol/Error.h"

namespace epivol::gl {

std::atomic<std::uint64_t> Context::debugErrors{0};

namespace {

// Every Context on the same device gets the same EGLDisplay, and eglTerminate ends it for all of
// them (Mesa 22.3 has no EGL_KHR_display_reference): with two alive in one process (the daemon's
// main and small-render threads) the first one destroyed would take the driver from under the
// other. So initializations are counted per display, and the last user terminates it.
std::mutex displayMutex;
std::map<EGLDisplay, int> displayUsers;

bool initializeDisplay(EGLDisplay display, EGLint* major, EGLint* minor) {
  std::lock_guard lock(displayMutex);
  if (!eglInitialize(display, major, minor)) return false;
  ++displayUsers[display];
  return true;
}

void terminateDisplay(EGLDisplay display) {
  std::lock_guard lock(displayMutex);
  const auto it = displayUsers.find(display);
  if (it != displayUsers.end() && --it->second > 0) return;
  if (it != displayUsers.end()) displayUsers.erase(it);
  eglTerminate(display);
}

void APIENTRY debugCallback(GLenum /*source*/, GLenum type, GLuint id, GLenum severity,
                            GLsizei /*length*/, const GLchar* message, const void* /*user*/) {
  if (severity == GL_DEBUG_SEVERITY_NOTIFICATION) {
    spdlog::trace("GL [{}] {}", id, message);
  } else if (type == GL_DEBUG_TYPE_ERROR || severity == GL_DEBUG_SEVERITY_HIGH) {
    if (type == GL_DEBUG_TYPE_ERROR) ++Context::debugErrors;
    spdlog::error("GL [{}] {}", id, message);
  } else {
    spdlog::debug("GL [{}] {}", id, message);
  }
}

std::string glString(GLenum name) {
  const auto* s = reinterpret_cast<const char*>(glGetString(name));
  return s ? s : "";
}

bool hasGlExtension(const char* name) {
  GLint n = 0;
  glGetIntegerv(GL_NUM_EXTENSIONS, &n);
  for (GLint i = 0; i < n; ++i) {
    const auto* e = reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, i));
    if (e && std::string(e) == name) return true;
  }
  return false;
}

}  // namespace

bool Context::tryDisplay(EGLDisplay display, const std::string& platform, std::string& why) {
  if (display == EGL_NO_DISPLAY) {
    why += platform + ": no display; ";
    return false;
  }
  EGLint major = 0, minor = 0;
  if (!initializeDisplay(display, &major, &minor)) {
    why += platform + ": eglInitialize failed (0x" + std::to_string(eglGetError()) + "); ";
    return false;
  }
  if (!eglBindAPI(EGL_OPENGL_API)) {
    why += platform + ": no desktop OpenGL API; ";
    terminateDisplay(display);
    return false;
  }
  const EGLint configAttribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint numConfigs = 0;
  eglChooseConfig(display, configAttribs, &config, 1, &numConfigs);
  if (numConfigs < 1) {
    if (!epoxy_has_egl_extension(display, "EGL_KHR_no_config_context")) {
      why += platform + ": no OpenGL config; ";
      terminateDisplay(display);
      return false;
    }
    config = EGL_NO_CONFIG_KHR;
  }
  std::vector<EGLint> ctxAttribs = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                    EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT};
  ctxAttribs.push_back(EGL_NONE);
  EGLContext ctx = eglCreateContext(display, config, EGL_NO_CONTEXT, ctxAttribs.data());
  if (ctx == EGL_NO_CONTEXT) {
    why += platform + ": no OpenGL 4.3 core context (EGL error 0x" +
           std::to_string(eglGetError()) + "); ";
    terminateDisplay(display);
    return false;
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    why += platform + ": surfaceless eglMakeCurrent failed; ";
    eglDestroyContext(display, ctx);
    terminateDisplay(display);
    return false;
  }
  display_ = display;
  context_ = ctx;
  info_.platform = platform;
  return true;
}

std::vector<TaskThread> processThreads() {
  std::vector<TaskThread> threads;
  if (DIR* dir = opendir("/proc/self/task")) {
    while (const dirent* e = readdir(dir)) {
      if (e->d_name[0] == '.') continue;
      std::ifstream comm(std::string("/proc/self/task/") + e->d_name + "/comm");
      TaskThread t{std::atoi(e->d_name), {}};
      std::getline(comm, t.name);
      threads.push_back(t);
    }
    closedir(dir);
  }
  std::sort(threads.begin(), threads.end(), [](const TaskThread& a, const TaskThread& b) { return a.tid < b.tid; });
  return threads;
}

namespace {

// Pins the threads the driver started since `before` (pinnedPlacement); returns how many.
int pinDriverThreads(const std::vector<TaskThread>& before) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return 0;
  std::vector<int> cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &allowed)) cpus.push_back(c);
  const int self = static_cast<int>(syscall(SYS_gettid));
  std::string creator;  // the name llvmpipe's unnamed threads inherit
  std::vector<TaskThread> started;
  for (const TaskThread& t : processThreads()) {
    if (t.tid == self) creator = t.name;
    const bool old = std::any_of(before.begin(), before.end(), [&](const TaskThread& b) { return b.tid == t.tid; });
    if (!old) started.push_back(t);
  }
  int pinned = 0;
  for (const auto& [tid, cpu] : pinnedPlacement(started, creator, cpus)) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    if (sched_setaffinity(tid, sizeof one, &one) == 0) ++pinned;
  }
  return pinned;
}

}  // namespace

Context::Context(bool debugOutput) {
  // llvmpipe starts its threads when the display is initialised (pinDriverThreads).
  const bool pinning = !envOff("EPIVOL_PIN_THREADS");
  const std::vector<TaskThread> before = pinning ? processThreads() : std::vector<TaskThread>{};
  std::string why;
  bool ok = false;
  if (epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_device_enumeration") &&
      epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_device")) {
    EGLint count = 0;
    eglQueryDevicesEXT(0, nullptr, &count);
    std::vector<EGLDeviceEXT> devices(static_cast<size_t>(std::max(count, 0)));
    if (count > 0) eglQueryDevicesEXT(count, devices.data(), &count);
    // EPIVOL_EGL_DEVICE picks one device; otherwise hardware devices are tried before Mesa's
    // software device, so a GPU wins where there is one.
    std::vector<EGLDeviceEXT> order;
    if (const char* pick = std::getenv("EPIVOL_EGL_DEVICE"); pick && *pick) {
      const int i = std::atoi(pick);
      if (i >= 0 && i < count) order.push_back(devices[i]);
    } else {
      std::vector<EGLDeviceEXT> software;
      for (EGLDeviceEXT d : devices) {
        const char* ext = eglQueryDeviceStringEXT(d, EGL_EXTENSIONS);
        const bool isSoftware = ext && std::string(ext).find("EGL_MESA_device_software") !=
                                           std::string::npos;
        (isSoftware ? software : order).push_back(d);
      }
      order.insert(order.end(), software.begin(), software.end());
    }
    for (size_t i = 0; i < order.size() && !ok; ++i)
      ok = tryDisplay(eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, order[i], nullptr),
                      "device", why);
  } else {
    why += "device: EGL_EXT_device_enumeration/EGL_EXT_platform_device missing; ";
  }
  if (!ok && epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) {
    ok = tryDisplay(eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                                             nullptr),
                    "surfaceless", why);
  } else if (!ok) {
    why += "surfaceless: EGL_MESA_platform_surfaceless missing; ";
  }
  if (!ok)
    throw Error("no headless OpenGL 4.3 core context: " + why +
                "install libegl-mesa0 and libgl1-mesa-dri (Mesa llvmpipe) or a GPU driver with EGL");

  info_.vendor = glString(GL_VENDOR);
  info_.renderer = glString(GL_RENDERER);
  info_.version = glString(GL_VERSION);
  GLint major = 0, minor = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &major);
  glGetIntegerv(GL_MINOR_VERSION, &minor);
  if (major * 10 + minor < 43)
    throw Error("OpenGL 4.3 core is required; the context is " + std::to_string(major) + "." +
                std::to_string(minor) + " (" + info_.renderer + ")");

  if (debugOutput) {
    glEnable(GL_DEBUG_OUTPUT);
    glDebugMessageCallback(debugCallback, nullptr);
  }
  caps_.clipControl = major * 10 + minor >= 45 || hasGlExtension("GL_ARB_clip_control");
  glGetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &caps_.maxArrayLayers);
  glGetIntegerv(GL_MAX_FRAMEBUFFER_LAYERS, &caps_.maxFramebufferLayers);
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &caps_.maxTextureSize);
  GLint64 ssbo = 0;
  glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &ssbo);
  caps_.maxStorageBlockBytes = static_cast<std::uint64_t>(std::max<GLint64>(ssbo, 0));
  GLint64 textureBuffer = 0;
  glGetInteger64v(GL_MAX_TEXTURE_BUFFER_SIZE, &textureBuffer);
  caps_.maxTextureBufferTexels = static_cast<std::uint64_t>(std::max<GLint64>(textureBuffer, 0));
  caps_.softwareLanes = softwareLanesOf(info_.renderer);
  if (caps_.softwareLanes > 0)
    caps_.softwareThreads = softwareThreadsOf(std::getenv("LP_NUM_THREADS"), std::thread::hardware_concurrency());
  caps_.int64 = hasGlExtension("GL_ARB_gpu_shader_int64");
  if (pinning && caps_.softwareLanes > 0) info_.pinnedThreads = pinDriverThreads(before);
  spdlog::debug("GL limits: texture {}, array layers {}, storage block {} bytes", caps_.maxTextureSize,
                caps_.maxArrayLayers, caps_.maxStorageBlockBytes);
  spdlog::info("GL context: {} via EGL {} ({}, {})", info_.renderer, info_.platform,
               info_.version, info_.vendor);
  if (info_.pinnedThreads > 0)
    spdlog::debug("{} of the software rasterizer's threads pinned one per CPU", info_.pinnedThreads);
}

int softwareLanesOf(const std::string& renderer) {
  if (renderer.rfind("llvmpipe", 0) != 0) return 0;
  const std::size_t bits = renderer.find(" bits)");
  if (bits == std::string::npos) return 0;
  std::size_t start = bits;
  while (start > 0 && std::isdigit(static_cast<unsigned char>(renderer[start - 1]))) --start;
  if (start == bits) return 0;
  const int width = std::stoi(renderer.substr(start, bits - start));
  return width >= 32 && width % 32 == 0 ? width / 32 : 0;
}

int softwareThreadsOf(const char* lpNumThreads, unsigned processors) {
  long threads = static_cast<long>(processors);
  if (lpNumThreads && *lpNumThreads) threads = std::strtol(lpNumThreads, nullptr, 10);
  return static_cast<int>(std::clamp<long>(threads, 1, 16));
}

std::vector<std::pair<int, int>> pinnedPlacement(const std::vector<TaskThread>& started,
                                                const std::string& creatorName, const std::vector<int>& cpus) {
  std::vector<std::pair<int, int>> placed;
  if (cpus.size() < 2) return placed;
  std::size_t rasterizer = 0, compute = 0;
  for (const TaskThread& t : started) {
    if (t.name.rfind("llvmpipe-", 0) == 0)
      placed.emplace_back(t.tid, cpus[rasterizer++ % cpus.size()]);
    else if (!creatorName.empty() && t.name == creatorName)
      placed.emplace_back(t.tid, cpus[compute++ % cpus.size()]);
  }
  return placed;
}

std::vector<std::uint32_t> dealtToThreads(const std::vector<std::uint32_t>& items, int threads) {
  const std::size_t t = static_cast<std::size_t>(std::max(threads, 1)), q = items.size() / t;
  std::vector<std::uint32_t> dealt(items);
  for (std::size_t share = 0; share < t; ++share)
    for (std::size_t j = 0; j < q; ++j) dealt[share * q + j] = items[j * t + share];
  return dealt;
}

Context::~Context() {
  if (display_ != EGL_NO_DISPLAY) {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
    terminateDisplay(display_);
  }
}

std::uint64_t Context::errors() const {
  std::uint64_t flags = 0;
  while (glGetError() != GL_NO_ERROR) ++flags;
  return debugErrors.load() + flags;
}

}  // namespace epivol::gl
