// libFuzzer target for the EPV1 decoders. The input is a list of frames, each a 2-byte
// little-endian length and that many bytes (a length past the end takes what is left), so every
// input is some multipart message. Beyond "no crash, no sanitizer report" it checks the
// properties the server and client rely on:
//   - a request that decodes re-encodes to one that decodes to the same value (and so for
//     replies), with the payload split over small frames;
//   - a request that fails yields an error reply that encodes and decodes back unchanged.
// Build and run with scripts/fuzz-protocol.sh.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include "epivol/protocol/Codec.h"

namespace {

using namespace epivol::protocol;

void check(bool condition, const char* what) {
  if (condition) return;
  std::fprintf(stderr, "decode_fuzzer: %s\n", what);
  std::abort();
}

Frames splitFrames(const std::uint8_t* data, std::size_t size) {
  Frames frames;
  std::size_t offset = 0;
  while (size - offset >= 2) {
    const std::size_t length = data[offset] | (std::size_t{data[offset + 1]} << 8);
    offset += 2;
    const std::size_t taken = std::min(length, size - offset);
    frames.emplace_back(data + offset, data + offset + taken);
    offset += taken;
  }
  return frames;
}

// Small limits reach every TOO_LARGE branch with inputs a few bytes long.
Limits tightLimits() {
  Limits limits;
  limits.maxViews = 8;
  limits.maxPixels = 64 * 64;
  limits.maxVolumePixels = 4 * 64 * 64;
  limits.maxPayloadBytes = 64;
  return limits;
}

void checkRequest(const Frames& frames, const Limits& limits) {
  const DecodedRequest decoded = decodeRequest(frames, limits);
  if (!decoded.ok()) {
    check(!decoded.error.message.empty(), "a failed decode has an empty message");
    const DecodedReply reply = decodeReply(encodeError(decoded.id, decoded.error));
    check(reply.ok(), "the error reply to a failed request does not decode");
    check(reply.id == decoded.id, "the error reply lost the request id");
    check(*reply.message == Reply(ErrorReply{decoded.error}), "the error reply changed");
    return;
  }
  check(decoded.id.has_value(), "a decoded request has no id");
  const DecodedRequest again =
      decodeRequest(encodeRequest(*decoded.id, *decoded.message, decoded.payload, 7), limits);
  check(again.ok(), "a re-encoded request does not decode");
  check(again.id == decoded.id, "request id changed in a round trip");
  check(*again.message == *decoded.message, "request changed in a round trip");
  check(again.payload == decoded.payload, "request payload changed in a round trip");
}

void checkReply(const Frames& frames) {
  const DecodedReply decoded = decodeReply(frames);
  if (!decoded.ok()) {
    check(!decoded.error.message.empty(), "a failed decode has an empty message");
    return;
  }
  Frames encoded;
  try {
    encoded = encodeReply(decoded.id, *decoded.message, decoded.payload, 5);
  } catch (const std::length_error&) {
    // Documented: numbers may print longer than they were sent ("1" -> "1.0"), so a reply header
    // close to kMaxHeaderBytes may not fit once re-encoded.
    return;
  }
  const DecodedReply again = decodeReply(encoded);
  check(again.ok(), "a re-encoded reply does not decode");
  check(again.id == decoded.id, "reply id changed in a round trip");
  check(*again.message == *decoded.message, "reply changed in a round trip");
  check(again.payload == decoded.payload, "reply payload changed in a round trip");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Frames frames = splitFrames(data, size);
  static const Limits tight = tightLimits();
  checkRequest(frames, Limits{});
  checkRequest(frames, tight);
  checkReply(frames);
  return 0;
}
