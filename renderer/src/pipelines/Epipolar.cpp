// The thesis's two-stage epipolar pipeline (chapter 3).
//   Stage 1, SourceAcquisition (epipolar/SourceLayers.h): depth peeling from the source cameras
//     (centre, or both ends), stopping when an occlusion query counts no fragment or at the
//     layer limit; or single pass: fragment lists resolved into all layers at once.
//   Stage 2, interpolation: ComputeInterpolator (default; epipolar/ComputeInterpolator.h) or
//     GeometryInterpolator (CaptureActivePixels + DrawDepthLayer, epipolar/GeometryInterpolator.h).
//   The source cameras and the views each serves: epipolar/SourceSet.h; layer reduction:
//   epipolar/LayerReduction.h; conservative visibility estimation (layer k + 1 masked by what
//   layer k hides from the whole rail): epipolar/VisibilityEstimation.h.
// Layers are interleaved with interpolation (peel k, capture k, draw k, peel k + 1, ...), so
// memory holds two layers, not ten: the thesis names this as the way to bound memory.
#include <algorithm>
#include <array>
#include <cmath>

#include "epipolar/ComputeInterpolator.h"
#include "epipolar/DepthPeeler.h"
#include "epipolar/GeometryInterpolator.h"
#include "epipolar/LayerReduction.h"
#include "epipolar/SourceSet.h"
#include "epipolar/SinglePassAcquisition.h"
#include "epipolar/VisibilityEstimation.h"
#include "pipelines/Pipeline.h"

namespace epivol {
namespace {

class EpipolarPipeline final : public PipelineImpl {
 public:
  EpipolarPipeline(ProgramCache& programs, bool dual)
      : dual_(dual), peeler_(programs), singlePass_(programs, peeler_), interpolator_(programs),
        compute_(programs), visibility_(programs) {}

  ViewVolume::Layout layout(const RenderOptions& o) const override {
    return o.interpolator == Interpolator::Compute ? ViewVolume::Layout::Lines : ViewVolume::Layout::ByPlane;
  }

  void render(FrameInputs& in) override {
    const std::vector<SourceCamera> sources = sourceSet(in.rail, dual_);
    const std::uint64_t pixels = static_cast<std::uint64_t>(in.options.width) * in.options.height;
    const bool compute = in.options.interpolator == Interpolator::Compute;
    if (compute)
      compute_.beginFrame(in);
    else
      interpolator_.beginFrame(in);
    // Dynamic layer reduction (thesis 3.4.4): when the last frame had the same scene, rail and
    // options, peel exactly the layers it found non-empty, with buffers sized from its counts,
    // and read this frame's occlusion queries only at the end (one frame late): no stall per
    // layer and no geometry pass that only proves a layer empty. Otherwise probe: peel until a
    // query counts zero, waiting for each.
    const Acquisition acquire =
        resolveAcquisition(in.options.acquisition, plan_.matches(in) ? plan_.deepest() : 0);
    SourceAcquisition& acquisition =
        acquire == Acquisition::SinglePass ? static_cast<SourceAcquisition&>(singlePass_) : peeler_;
    in.counters["acquisition_single_pass"] = acquire == Acquisition::SinglePass ? 1 : 0;
    if (in.options.visibility) visibility_.beginFrame(in);
    acquisition.useVisibility(in.options.visibility ? &visibility_ : nullptr);
    in.counters["visibility"] = in.options.visibility ? 1 : 0;
    // Single pass knows every layer's exact count once a source is acquired: it needs no plan.
    const bool planned = in.options.layerReduction && acquire == Acquisition::Peel &&
                         plan_.matches(in);
    const int maxLayers = in.options.maxLayers;
    std::vector<std::vector<std::uint64_t>> counts(sources.size());
    int totalLayers = 0;
    std::vector<int> layersOf(sources.size(), 0);
    bool overflow = false;
    for (size_t s = 0; s < sources.size(); ++s) {
      const int layers = acquisition.acquire(in, sources[s], static_cast<int>(s),
                                             planned ? static_cast<int>(plan_.counts[s].size()) : maxLayers);
      const bool late = planned && !acquisition.countsExact();
      int drawn = 0;
      for (int k = 0; k < layers; ++k) {
        const LayerTextures& layer = acquisition.layer(in, k);
        std::uint64_t capacity;
        if (late) {
          // Room for the scene to change a little before the frame after notices.
          capacity = plan_.counts[s][k] + plan_.counts[s][k] / 4 + 1024;
        } else {
          capacity = acquisition.nonEmpty(k);
          counts[s].push_back(capacity);
          if (capacity == 0) break;
        }
        if (compute)
          compute_.interpolate(in, sources, s, layer);
        else
          interpolator_.interpolate(in, sources[s], static_cast<int>(sources.size()), layer, capacity);
        ++drawn;
      }
      if (late) {
        for (int k = 0; k < layers; ++k) {
          const std::uint64_t c = acquisition.nonEmpty(k);
          overflow |= std::min(c, pixels) > plan_.counts[s][k] + plan_.counts[s][k] / 4 + 1024;
          counts[s].push_back(c);
        }
      }
      // Per layer: exact non-empty pixels (single pass) or occlusion-query samples (peeling).
      const std::string unit = acquisition.countsExact() ? "_pixels" : "_samples";
      for (size_t k = 0; k < counts[s].size(); ++k)
        in.counters["source" + std::to_string(s) + "_layer" + std::to_string(k) + unit] =
            static_cast<double>(counts[s][k]);
      in.counters["layers_source" + std::to_string(s)] = drawn;
      layersOf[s] = drawn;
      totalLayers += drawn;
    }
    // Next frame's plan: the non-empty layers; every kProbeInterval frames one more layer past
    // the deepest non-empty one is peeled, in case the scene has grown a layer.
    plan_.remember(in, counts, overflow);
    in.counters["layer_reduction"] = planned ? 1 : 0;
    in.counters["layers"] = totalLayers;
    in.counters["source_views"] = static_cast<double>(sources.size());
    in.counters["active_pixels"] =
        static_cast<double>(compute ? compute_.activePixels() : interpolator_.activePixels());
    acquisition.report(in);
    if (in.options.visibility) visibility_.report(in, layersOf);
    if (!compute) in.memory["active_pixel_buffer"] = interpolator_.bufferBytes();
  }

 private:

  bool dual_;
  DepthPeeler peeler_;
  SinglePassAcquisition singlePass_;
  GeometryInterpolator interpolator_;
  ComputeInterpolator compute_;
  VisibilityEstimation visibility_;
  LayerPlan plan_;
};

}  // namespace

std::unique_ptr<PipelineImpl> makeEpipolarPipeline(ProgramCache& programs, bool dual) {
  return std::make_unique<EpipolarPipeline>(programs, dual);
}

}  // namespace epivol
