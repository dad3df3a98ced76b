// epivold: the Epivol render daemon. Flags, limits, shutdown and security: server/README.md.
#include <pthread.h>
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdlib>
#include <cstring>

#include "Config.h"
#include "Server.h"

int main(int argc, char** argv) {
  using namespace epivol::server;
  Config config;
  if (const auto exitCode = parseCommandLine(argc, argv, config)) return *exitCode;
  spdlog::set_default_logger(spdlog::stderr_color_mt("epivold"));
  spdlog::set_level(spdlog::level::from_str(config.logLevel));

  // SIGINT and SIGTERM are taken by sigwait below and nowhere else: blocked here, before any
  // thread starts, every thread inherits the mask, so a signal never interrupts a socket or GL
  // call half way. SIGPIPE must not kill the daemon when a client's connection breaks.
  sigset_t stopSignals;
  sigemptyset(&stopSignals);
  sigaddset(&stopSignals, SIGINT);
  sigaddset(&stopSignals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  try {
    Server server(config);
    for (const std::string& endpoint : server.endpoints()) {
      spdlog::info("listening on {}", endpoint);
    }
    if (config.curve) {
      spdlog::info("CURVE on: server key {}, {} client keys allowed",
                   config.curve->server.publicKey, config.curve->allowedClients.size());
    }
    int signal = 0;
    sigwait(&stopSignals, &signal);
    spdlog::info("{}: stopping within {} ms", strsignal(signal), config.shutdownTimeout.count());
    if (!server.stop(std::chrono::steady_clock::now() + config.shutdownTimeout)) {
      // A frame still rendering cannot be interrupted; the promise is to exit within the bound.
      spdlog::warn("the running request did not end within {} ms; exiting without it",
                   config.shutdownTimeout.count());
      spdlog::shutdown();
      std::_Exit(EXIT_SUCCESS);
    }
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return EXIT_FAILURE;
  }
  spdlog::info("stopped");
  return EXIT_SUCCESS;
}
