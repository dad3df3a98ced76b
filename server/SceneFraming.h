#pragma once
// The camera rail of a render request: what the client gave, and for what it left out the
// framing the protocol promises (protocol/README.md, render): the scene's own default camera
// when it has one (the built-in atrium), else a rail in front of the scene's bounds looking at
// their centre; near and far bracketing the bounds.
#include "epivol/CameraRail.h"
#include "epivol/protocol/Messages.h"

namespace epivol::server {

// RequestError BAD_REQUEST naming the problem when the result is no valid rail.
RailParams railFor(const protocol::RailSpec& spec, const Bounds& bounds, double aspect,
                   const std::optional<ViewHint>& hint = std::nullopt);

}  // namespace epivol::server
