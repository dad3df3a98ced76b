#pragma once
// Dynamic layer reduction (thesis 3.4.4): when the last frame had the same scene, rail and
// options, peel exactly the layers it found non-empty, with buffers sized from its counts, and
// read this frame's occlusion queries only at the end (one frame late). Every kProbeInterval
// frames one layer past the deepest non-empty one is peeled again in case the scene grew one.
#include <cstdint>
#include <algorithm>
#include <vector>

#include "pipelines/Pipeline.h"

namespace epivol {

struct LayerPlan {
  std::uint64_t sceneId = 0;
  RailParams rail;
  RenderOptions options;
  bool valid = false;
  int sinceProbe = 0;
  std::vector<std::vector<std::uint64_t>> counts;  // per source, per layer to peel
  static constexpr int kProbeInterval = 8;

  // The most layers a source had in the remembered frame.
  int deepest() const {
    size_t d = 0;
    for (const auto& c : counts) d = std::max(d, c.size());
    return static_cast<int>(d);
  }

  bool matches(const FrameInputs& in) const {
    const RailParams& a = rail;
    const RailParams& b = in.rail.params();
    const RenderOptions& o = in.options;
    return valid && sceneId == in.sceneId && a.center == b.center && a.target == b.target &&
           a.up == b.up && a.views == b.views && a.baseline == b.baseline &&
           a.fovDeg == b.fovDeg && a.aspect == b.aspect && a.nearPlane == b.nearPlane &&
           a.farPlane == b.farPlane && a.focus == b.focus && options.width == o.width &&
           options.height == o.height && options.maxLayers == o.maxLayers &&
           options.depthOffset == o.depthOffset && options.visibility == o.visibility &&
           options.coverage == o.coverage;  // extent sweeps thin triangles: other layers
  }

  void remember(const FrameInputs& in, const std::vector<std::vector<std::uint64_t>>& measured,
                bool overflow) {
    sceneId = in.sceneId;
    rail = in.rail.params();
    options = in.options;
    valid = !overflow;  // a layer outgrew its buffer: probe again next frame
    const bool probe = ++sinceProbe >= kProbeInterval;
    if (probe) sinceProbe = 0;
    counts.assign(measured.size(), {});
    for (size_t s = 0; s < measured.size(); ++s) {
      for (std::uint64_t c : measured[s]) {
        if (c == 0) break;
        counts[s].push_back(c);
      }
      const bool deepestFull = !counts[s].empty() && counts[s].size() == measured[s].size();
      if (probe && deepestFull && static_cast<int>(counts[s].size()) < in.options.maxLayers)
        counts[s].push_back(counts[s].back());
    }
  }
};

}  // namespace epivol
