#include "ZapHandler.h"

#include <spdlog/spdlog.h>

#include <zmq_addon.hpp>

#include "epivol/protocol/CurveKeys.h"

namespace epivol::server {
namespace {

constexpr const char* kZapEndpoint = "inproc://zeromq.zap.01";
constexpr const char* kStopEndpoint = "inproc://epivold-zap-stop";

// RFC 27 request frames.
enum ZapFrame { kVersion, kRequestId, kDomain, kAddress, kIdentity, kMechanism, kCredentials };

}  // namespace

ZapHandler::ZapHandler(zmq::context_t& context, std::string domain,
                       const std::vector<std::string>& allowedKeys)
    : domain_(std::move(domain)),
      allowed_(allowedKeys.begin(), allowedKeys.end()),
      handler_(context, zmq::socket_type::rep),
      stopReceiver_(context, zmq::socket_type::pair),
      stopSender_(context, zmq::socket_type::pair) {
  for (zmq::socket_t* socket : {&handler_, &stopReceiver_, &stopSender_}) {
    socket->set(zmq::sockopt::linger, 0);
  }
  handler_.bind(kZapEndpoint);
  stopReceiver_.bind(kStopEndpoint);
  stopSender_.connect(kStopEndpoint);
  thread_ = std::thread(&ZapHandler::run, this);
}

ZapHandler::~ZapHandler() {
  stopSender_.send(zmq::str_buffer("stop"), zmq::send_flags::none);
  thread_.join();
}

bool ZapHandler::admits(const std::vector<zmq::message_t>& request, std::string& why) const {
  if (request.size() <= kMechanism) {
    why = "malformed ZAP request";
    return false;
  }
  if (request[kDomain].to_string_view() != domain_) {
    why = "ZAP domain \"" + request[kDomain].to_string() + "\" is not epivold's";
    return false;
  }
  if (request[kMechanism].to_string_view() != "CURVE" || request.size() <= kCredentials ||
      request[kCredentials].size() != 32) {
    why = "mechanism " + request[kMechanism].to_string() + " without a CURVE key";
    return false;
  }
  char key[protocol::kCurveKeyChars + 1] = {};
  zmq_z85_encode(key, request[kCredentials].data<std::uint8_t>(), 32);
  if (!allowed_.contains(key)) {
    why = std::string("client key ") + key + " is not in --allow";
    return false;
  }
  return true;
}

void ZapHandler::run() {
  zmq::pollitem_t items[] = {{handler_.handle(), 0, ZMQ_POLLIN, 0},
                             {stopReceiver_.handle(), 0, ZMQ_POLLIN, 0}};
  while (true) {
    zmq::poll(items, 2);
    if (items[1].revents & ZMQ_POLLIN) return;
    if (!(items[0].revents & ZMQ_POLLIN)) continue;
    std::vector<zmq::message_t> request;
    if (!zmq::recv_multipart(handler_, std::back_inserter(request))) continue;
    std::string why;
    const bool ok = admits(request, why);
    if (!ok) {
      spdlog::warn("refused a connection from {}: {}",
                   request.size() > kAddress ? request[kAddress].to_string() : "?", why);
    }
    // A REP socket must answer every request, even a malformed one, or it stops receiving.
    const std::string requestId =
        request.size() > kRequestId ? request[kRequestId].to_string() : "";
    const std::string status = ok ? "200" : "400";
    std::vector<zmq::const_buffer> reply = {
        zmq::str_buffer("1.0"), zmq::buffer(requestId),
        zmq::buffer(status),    zmq::buffer(ok ? std::string_view("OK") : why),
        zmq::str_buffer(""),    zmq::str_buffer("")};
    zmq::send_multipart(handler_, reply);
  }
}

}  // namespace epivol::server
