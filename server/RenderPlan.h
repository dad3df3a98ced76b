#pragma once
// What a render request will cost, worked out from the request alone before it is accepted:
// the renderer's options, the quilt layout, GPU and host bytes from the renderer's cost model
// (epivol::estimateFrame) plus the encoder's buffers. The I/O thread refuses a request that
// does not fit (TOO_LARGE or BAD_REQUEST, before `accepted`); the render thread plans again
// with the same function, so both agree.
#include <cstdint>
#include <optional>

#include "Config.h"
#include "epivol/Error.h"
#include "epivol/Quilt.h"
#include "epivol/Renderer.h"
#include "epivol/protocol/Codec.h"

namespace epivol::server {

struct RenderPlan {
  RenderOptions options;
  std::optional<QuiltLayout> quilt;
  std::optional<Calibration> native;  // a native image of this panel instead of slices or a quilt
  ReadOptions read;                   // refocus, for every read of the frame
  FrameCost frame;               // the renderer's share (with a native image's read counted in)
  std::uint64_t hostBytes = 0;   // frame.hostBytes + encoding the largest message
  std::uint64_t messageBytes = 0;  // estimated encoded size of the largest message
};

// Throws RequestError (TOO_LARGE, BAD_REQUEST) naming the value and the limit.
RenderPlan planRender(const protocol::RenderRequest& request, const Config& config,
                      const RenderLimits& limits);

// epivol::Error from the renderer as the protocol error whose fault it is: a caller's mistake
// is BAD_REQUEST or TOO_LARGE, only a real failure INTERNAL.
protocol::ErrorInfo rendererError(const Error& error);

}  // namespace epivol::server
