#pragma once
// The ZAP handler (ZeroMQ RFC 27) that decides which CURVE clients get in: only public keys on
// the --allow list, only in epivold's ZAP domain. It answers on inproc://zeromq.zap.01 from its
// own thread, so authentication never waits for the I/O loop. The ROUTER sets
// ZMQ_ZAP_ENFORCE_DOMAIN, so if this handler is not running nobody gets in.
#include <set>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

namespace epivol::server {

class ZapHandler {
 public:
  // Binds the ZAP endpoint (before the ROUTER binds, so no handshake can come first) and starts
  // the thread.
  ZapHandler(zmq::context_t& context, std::string domain,
             const std::vector<std::string>& allowedKeys);
  ~ZapHandler();  // stops and joins the thread
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;

 private:
  void run();
  bool admits(const std::vector<zmq::message_t>& request, std::string& why) const;

  std::string domain_;
  std::set<std::string> allowed_;  // Z85
  zmq::socket_t handler_;          // REP, used by the thread only
  zmq::socket_t stopReceiver_;     // PAIR, used by the thread only
  zmq::socket_t stopSender_;       // PAIR, used by the owner only
  std::thread thread_;
};

}  // namespace epivol::server
