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
#include <chrono>
#include <cmath>

#include "epipolar/ComputeInterpolator.h"
#include "epipolar/DepthPeeler.h"
#include "epipolar/GeometryInterpolator.h"
#include "epipolar/HierarchicalSources.h"
#include "epipolar/LayerReduction.h"
#include "epipolar/ResolveShading.h"
#include "epipolar/SourceSet.h"
#include "epipolar/SinglePassAcquisition.h"
#include "epipolar/VisibilityEstimation.h"
#include "pipelines/Pipeline.h"

namespace epivol {
namespace {

class EpipolarPipeline final : public PipelineImpl {
 public:
  EpipolarPipeline(ProgramCache& programs, SourceStrategy strategy)
      : strategy_(strategy), peeler_(programs), singlePass_(programs, peeler_), interpolator_(programs),
        compute_(programs), resolve_(programs), visibility_(programs) {}

  ViewVolume::Layout layout(const RenderOptions& o) const override {
    return o.interpolator == Interpolator::Compute ? ViewVolume::Layout::Lines : ViewVolume::Layout::ByPlane;
  }

  void render(FrameInputs& in) override {
    const bool hierarchical = strategy_ == SourceStrategy::Hierarchical;
    const std::vector<SourceCamera> sources =
        hierarchical ? chooseSources(in) : sourceSet(in.rail, strategy_ == SourceStrategy::Dual);
    in.sourceOffsets.clear();
    for (const SourceCamera& s : sources) in.sourceOffsets.push_back(s.offset);
    const std::uint64_t pixels = static_cast<std::uint64_t>(in.options.width) * in.options.height;
    const bool compute = in.options.interpolator == Interpolator::Compute;
    // Resolve shading (Renderer::renderFrame has checked that the scene fits).
    const bool resolve = compute && in.options.shading == Shading::Resolve;
    const int ndlBits = resolve ? resolveFit(in.scene).ndlBits : 0;
    if (resolve)
      compute_.beginFrame(in, resolve_.beginFrame(in, ndlBits));
    else if (compute)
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
                         !hierarchical && plan_.matches(in);
    const int maxLayers = in.options.maxLayers;
    std::vector<std::vector<std::uint64_t>> counts(sources.size());
    int totalLayers = 0;
    std::vector<int> layersOf(sources.size(), 0);
    bool overflow = false;
    // Dual with the compute interpolator and single-pass acquisition keeps both sources' layers,
    // so that each source adds to the other's views only what the other does not hold (asked of
    // its depth layers, ComputeInterpolator); otherwise each source is interpolated as acquired.
    const bool keepBoth =
        compute && acquire == Acquisition::SinglePass && sources.size() == 2 && in.options.askNeighbour;
    singlePass_.keepSources(keepBoth ? 2 : 1);
    // The same with peeling where the layer plan has one layer a source (auto acquisition's
    // choice for a scene both ends see as one surface, resolveAcquisition): both first layers
    // are peeled before either is interpolated (DepthPeeler::peelFirstLayers). Without it each
    // source drew nearly all its quads into the other's views as well (the 1-D occlusion
    // estimate flags nearly every sample): the cube's stage 2.7 -> 2.1 ms (docs/BENCHMARKS.md (al)).
    const bool peelBoth = compute && acquire == Acquisition::Peel && planned && sources.size() == 2 &&
                          in.options.askNeighbour && plan_.counts.size() == 2 && plan_.counts[0].size() == 1 &&
                          plan_.counts[1].size() == 1;
    std::vector<DepthLayers> kept;
    auto acquireSource = [&](size_t s) {
      return std::min(maxLayers, acquisition.acquire(in, sources[s], static_cast<int>(s),
                                                     planned ? static_cast<int>(plan_.counts[s].size()) : maxLayers));
    };
    auto interpolateSource = [&](size_t s, int layers) {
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
        if (compute) {
          // Where the layers lie in arrays with exact counts (single pass), the non-empty ones
          // from mergedFrom on are drawn in one dispatch.
          int last = k;
          if (layer.arrays.depth && !late && k >= compute_.mergedFrom(in, s, kept))
            for (std::uint64_t next; last + 1 < layers && (next = acquisition.nonEmpty(last + 1)) > 0; ++last)
              counts[s].push_back(next);
          compute_.interpolate(in, sources, s, layer, kept, last - k + 1);
          drawn += last - k;
          k = last;
        } else {
          interpolator_.interpolate(in, sources[s], static_cast<int>(sources.size()), layer, capacity);
        }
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
    };
    if (keepBoth) {
      // Source 0's layers stay while source 1 is acquired, unless it fell back to peeling (its
      // layers are then peeled as they are asked for, for the camera acquired last).
      const int first = acquireSource(0);
      if (singlePass_.depthLayers(0).depth) {
        const int second = acquireSource(1);
        kept = {singlePass_.depthLayers(0), singlePass_.depthLayers(1)};
        singlePass_.select(0);
        interpolateSource(0, first);
        singlePass_.select(1);
        interpolateSource(1, second);
      } else {
        interpolateSource(0, first);
        interpolateSource(1, acquireSource(1));
      }
    } else if (peelBoth) {
      peeler_.peelFirstLayers(in, sources[0], sources[1]);
      kept = {peeler_.depthLayers(0), peeler_.depthLayers(1)};
      for (size_t s = 0; s < 2; ++s) interpolateSource(s, acquireSource(s));
    } else {
      for (size_t s = 0; s < sources.size(); ++s) interpolateSource(s, acquireSource(s));
    }
    // Next frame's plan: the non-empty layers; every kProbeInterval frames one more layer past
    // the deepest non-empty one is peeled, in case the scene has grown a layer.
    if (resolve) resolve_.shade(in, compute_.linesView(), ndlBits);
    in.counters["shading_resolve"] = resolve ? 1 : 0;
    plan_.remember(in, counts, overflow);
    in.counters["layer_reduction"] = planned ? 1 : 0;
    in.counters["layers"] = totalLayers;
    in.counters["source_views"] = static_cast<double>(sources.size());
    if (compute) {
      const ComputeInterpolator::Counts c = compute_.counts();
      in.counters["active_pixels"] = static_cast<double>(c.activePixels);
      in.counters["epipolar_quads"] = static_cast<double>(c.quads);
      in.counters["epipolar_lacking_quads"] = static_cast<double>(c.lackingQuads);
      in.counters["epipolar_rows"] = static_cast<double>(c.rows);
      in.counters["epipolar_front_quads"] = static_cast<double>(c.frontQuads);
      in.counters["epipolar_lacking_trimmed"] = static_cast<double>(c.lackingTrimmed);
    } else {
      in.counters["active_pixels"] = static_cast<double>(interpolator_.activePixels());
    }
    acquisition.report(in);
    if (in.options.visibility) visibility_.report(in, layersOf);
    if (!compute) in.memory["active_pixel_buffer"] = interpolator_.bufferBytes();
  }

 private:

  // Hierarchical acquisition (epipolar/HierarchicalSources.h): each candidate source view's first
  // layer rendered and read back for the heuristic; the chosen views, and why, in the counters.
  std::vector<SourceCamera> chooseSources(FrameInputs& in) {
    const CameraRail& rail = in.rail;
    const int w = in.options.width, h = in.options.height;
    RailDisparity d;
    d.k = 0.5 * w * rail.p00();
    d.invFocus = rail.params().focus ? 1.0 / *rail.params().focus : 0.0;
    int index = 0;
    auto renderDepth = [&](int view, double& ms) {
      const auto t0 = std::chrono::steady_clock::now();
      peeler_.acquire(in, {rail.offset(view), static_cast<double>(view)}, index++, 1);
      const LayerTextures& layer = peeler_.layer(in, 0);
      SourceDepth depth{w, h, std::vector<float>(static_cast<std::size_t>(w) * h)};
      glBindTexture(GL_TEXTURE_2D, layer.depth.id());
      glPixelStorei(GL_PACK_ALIGNMENT, 4);
      glGetTexImage(GL_TEXTURE_2D, 0, GL_RED, GL_FLOAT, depth.depth.data());
      glBindTexture(GL_TEXTURE_2D, 0);
      ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      return depth;
    };
    const HierarchyResult chosen = chooseHierarchicalSources(
        rail.views(), in.options.maxSourceViews, in.options.holeThreshold,
        in.options.heuristic == Heuristic::Erosion ? HoleHeuristic::Erosion : HoleHeuristic::Reprojection,
        [&](int v) { return rail.offset(v); }, d, renderDepth);
    in.timer.mark("hierarchy");
    std::vector<SourceCamera> sources;
    for (size_t i = 0; i < chosen.chosen.size(); ++i) {
      const SourceChoice& c = chosen.chosen[i];
      sources.push_back({rail.offset(c.view), static_cast<double>(c.view)});
      const std::string key = "hierarchy_source" + std::to_string(i);
      in.counters[key + "_view"] = c.view;
      if (c.rangeFirst >= 0) in.counters[key + "_holes_percent"] = c.holesPercent;
    }
    for (const SourceChoice& a : chosen.accepted)
      in.counters["hierarchy_range_" + std::to_string(a.rangeFirst) + "_" + std::to_string(a.rangeLast) +
                  "_holes_percent"] = a.holesPercent;
    in.counters["hierarchy_budget_stopped"] = chosen.budgetStopped ? 1 : 0;
    return sources;
  }

  SourceStrategy strategy_;
  DepthPeeler peeler_;
  SinglePassAcquisition singlePass_;
  GeometryInterpolator interpolator_;
  ComputeInterpolator compute_;
  ResolveShading resolve_;
  VisibilityEstimation visibility_;
  LayerPlan plan_;
};

}  // namespace

std::unique_ptr<PipelineImpl> makeEpipolarPipeline(ProgramCache& programs, SourceStrategy strategy) {
  return std::make_unique<EpipolarPipeline>(programs, strategy);
}

}  // namespace epivol
