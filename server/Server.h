#pragma once
// epivold's server: the ROUTER socket(s), the I/O thread that serves them, the render thread
// and the ZAP handler. No ZeroMQ or GL type appears here.
//
// Threads: the I/O thread owns the ROUTER; it decodes requests, answers ping, stats and cancel
// itself, queues the rest for the render thread, and sends every reply (its own, and those the
// render thread pushes through an inproc socket). The render thread owns the GL context. The
// ZAP thread authenticates CURVE clients. The owner's thread only starts and stops the server.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "Config.h"

namespace epivol::server {

class Server {
 public:
  // Creates the GL context, binds every endpoint and starts serving. Throws std::exception with
  // a message for the operator (no GL, an endpoint that cannot be bound, ...).
  explicit Server(const Config& config);
  // Stops first if stop() was not called (without a deadline).
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // The endpoints as bound (a tcp port given as * shows the port it got).
  const std::vector<std::string>& endpoints() const;

  // Graceful stop: new requests are answered SHUTTING_DOWN, queued ones too, the running one
  // ends at its next stop check, replies are flushed, then every thread ends. Returns false if
  // `deadline` came first: threads are then still running, so the caller should end the process
  // (std::_Exit) rather than destroy the Server.
  bool stop(std::chrono::steady_clock::time_point deadline);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epivol::server
