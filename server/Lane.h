#pragma once
// The daemon's two render threads (RenderWorker): the main one runs every kind of job, the
// small lane only small ones (isSmallJob), each on a GL context of its own.
#include <string_view>

namespace epivol::server {

enum class Lane { Main, Small };
inline constexpr int kLanes = 2;
inline std::string_view laneName(Lane lane) { return lane == Lane::Small ? "small" : "main"; }

}  // namespace epivol::server
