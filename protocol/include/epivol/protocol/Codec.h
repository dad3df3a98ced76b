#pragma once
// Encoding and decoding of EPV1 messages as lists of frames (one ZeroMQ multipart message, the
// server's ROUTER identity frame excluded). Pure: no sockets, so it is unit-tested and fuzzed on
// its own. Server: decodeRequest + encodeReply/encodeError. Client: encodeRequest + decodeReply.
//
// Decoders never throw and validate everything before allocating anything sized by the message:
// sizes are checked against the protocol constants below and the caller's Limits first.
// Encoders throw std::invalid_argument for a caller bug (payload on a type that takes none, or
// missing where one is required; a request id the server would refuse; a non-error reply without
// an id; duplicate stage names) and std::length_error when the header would exceed
// kMaxHeaderBytes. They do not re-validate field values: the receiver's decoder does.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "epivol/protocol/Devices.h"
#include "epivol/protocol/Errors.h"
#include "epivol/protocol/Messages.h"

namespace epivol::protocol {

using Frame = std::vector<std::uint8_t>;
using Frames = std::vector<Frame>;
using Payload = std::vector<std::uint8_t>;  // a message's payload frames, concatenated

inline constexpr std::string_view kMagic = "EPV1";           // frame 0
inline constexpr std::size_t kMaxHeaderBytes = 64 * 1024;    // frame 1
inline constexpr std::size_t kMaxFrameBytes = 16 << 20;      // each payload frame
inline constexpr std::size_t kMaxIdChars = 64;               // Unicode code points
inline constexpr std::size_t kMaxNameChars = 128;            // scene and builtin names
inline constexpr std::size_t kMaxPathChars = 1024;           // load_scene path
inline constexpr std::size_t kMaxErrorMessageBytes = 1024;   // longer messages are cut

// The server's configured limits. Exceeding one gives TOO_LARGE "needed X, limit Y" before the
// server allocates anything. The defaults suit a test server; epivold passes its own.
struct Limits {
  std::uint64_t maxViews = 2048;
  std::uint64_t maxPixels = 4096ull * 4096;        // one view, width * height
  std::uint64_t maxVolumePixels = 1ull << 30;      // views * width * height; for a quilt
                                                   // cols * rows * width * height
  std::uint64_t maxPayloadBytes = 256ull << 20;    // a load_scene .glb
};

// Result of a decode. On success `message` is set and `payload` holds the payload bytes. On
// failure `message` is empty and `error` says why; `id` is still set when the header parsed and
// carried a valid id, so the error reply can keep it (null otherwise, as the protocol requires).
template <class Message>
struct Decoded {
  std::optional<std::string> id;
  std::optional<Message> message;
  ErrorInfo error;  // meaningful only when !ok()
  Payload payload;
  bool ok() const { return message.has_value(); }
};
using DecodedRequest = Decoded<Request>;
using DecodedReply = Decoded<Reply>;

// Server side.
DecodedRequest decodeRequest(const Frames& frames, const Limits& limits = {});
// The payload is split into frames of at most maxFrameBytes (1..kMaxFrameBytes; tests use small
// values). Only slice and quilt take (and need) a payload. `id` may be empty only for an error.
Frames encodeReply(const std::optional<std::string>& id, const Reply& reply,
                   std::span<const std::uint8_t> payload = {},
                   std::size_t maxFrameBytes = kMaxFrameBytes);
// The reply to a failed decodeRequest: encodeError(decoded.id, decoded.error).
Frames encodeError(const std::optional<std::string>& id, const ErrorInfo& error);

// Client side. Only load_scene with a Glb source takes (and needs) a payload.
Frames encodeRequest(const std::string& id, const Request& request,
                     std::span<const std::uint8_t> payload = {},
                     std::size_t maxFrameBytes = kMaxFrameBytes);
// Replies are read leniently where it helps forward compatibility (unknown fields are ignored)
// and strictly everywhere else; failures use the same codes as decodeRequest.
DecodedReply decodeReply(const Frames& frames);

}  // namespace epivol::protocol
