#include "RenderPlan.h"

#include "RequestError.h"
#include "epivol/Error.h"

namespace epivol::server {

using protocol::ErrorCode;

namespace {

Pipeline toRenderer(protocol::Pipeline pipeline) {
  switch (pipeline) {
    case protocol::Pipeline::Deferred:
      return Pipeline::Deferred;
    case protocol::Pipeline::Multiview:
      return Pipeline::Multiview;
    case protocol::Pipeline::Center:
      return Pipeline::Center;
    case protocol::Pipeline::Dual:
      return Pipeline::Dual;
    case protocol::Pipeline::Hierarchical:
      return Pipeline::Hierarchical;
  }
  throw RequestError(ErrorCode::Internal, "unmapped pipeline");
}

Interpolator toRenderer(protocol::Interpolator interpolator) {
  return interpolator == protocol::Interpolator::Geometry ? Interpolator::Geometry
                                                          : Interpolator::Compute;
}

Shading toRenderer(protocol::Shading shading) {
  return shading == protocol::Shading::Resolve ? Shading::Resolve : Shading::Source;
}

Coverage toRenderer(protocol::Coverage coverage) {
  return coverage == protocol::Coverage::Extent  ? Coverage::Extent
         : coverage == protocol::Coverage::Point ? Coverage::Point
                                                 : Coverage::Auto;
}

Acquisition toRenderer(protocol::Acquisition acquisition) {
  return acquisition == protocol::Acquisition::SinglePass ? Acquisition::SinglePass
         : acquisition == protocol::Acquisition::Peel     ? Acquisition::Peel
                                                          : Acquisition::Auto;
}

// The renderer's options from the request's, field by field (protocol/README.md, render).
void applySettings(const protocol::RenderSettings& settings, RenderOptions& options) {
  options.ssao = settings.ssao;
  options.specular = settings.specular;
  options.depth = settings.depth;
  options.maxLayers = settings.maxLayers;
  options.depthOffset = settings.depthOffset;
  options.layerReduction = settings.layerReduction;
  options.coalesce = settings.coalesce;
  options.visibility = settings.visibility;
  options.interpolator = toRenderer(settings.interpolator);
  options.acquisition = toRenderer(settings.acquisition);
  options.shading = toRenderer(settings.shading);
  options.coverage = toRenderer(settings.coverage);
  options.heuristic = settings.heuristic == protocol::Heuristic::Erosion ? Heuristic::Erosion
                                                                        : Heuristic::Reprojection;
  options.holeThreshold = settings.holeThreshold;
  options.maxSourceViews = settings.maxSourceViews;
  // The decoder bounds the budget to 2^20 MiB, so the product is exact in 64 bits.
  options.fragmentBudget = static_cast<std::uint64_t>(settings.fragmentBudgetMiB * 1048576.0);
  static_assert(protocol::kMaxSpecSplits == kMaxSpecularSplits, "the wire bounds spec_splits as the renderer does");
  options.specularMode = settings.specMode == protocol::SpecMode::Piecewise ? SpecularMode::Piecewise
                                                                            : SpecularMode::Fragment;
  options.specularSplits = settings.specSplits;
}

// Bytes per pixel of the encoder's buffers for one image: the 8-bit (or half) copy, the encoded
// file, and the frames the protocol copies it into.
std::uint64_t encodeBytesPerPixel(protocol::ImageFormat format) {
  switch (format) {
    case protocol::ImageFormat::Rgba8:
      return 4 + 4;  // sRGB8 pixels (moved into the payload) + the frames
    case protocol::ImageFormat::Png:
      return 4 + 4 + 4;  // sRGB8 pixels, the PNG (at worst about as large), the frames
    case protocol::ImageFormat::Exr:
      return 8 + 8 + 8;  // half RGBA, the EXR, the frames
  }
  return 24;
}

std::uint64_t encodedBytesPerPixel(protocol::ImageFormat format) {
  return format == protocol::ImageFormat::Exr ? 8 : 4;
}

}  // namespace

protocol::ErrorInfo rendererError(const Error& error) {
  switch (error.kind()) {
    case ErrorKind::BadInput:
      return protocol::makeError(ErrorCode::BadRequest, error.what());
    case ErrorKind::TooLarge:
      return protocol::makeError(ErrorCode::TooLarge, error.what());
    case ErrorKind::Failure:
      break;
  }
  return protocol::makeError(ErrorCode::Internal, error.what());
}

RenderPlan planRender(const protocol::RenderRequest& request, const Config& config,
                      const RenderLimits& limits) {
  RenderPlan plan;
  plan.options.pipeline = toRenderer(request.pipeline);
  plan.options.width = request.width;
  plan.options.height = request.height;
  applySettings(request.settings, plan.options);
  plan.read.refocus = request.refocus;
  const int views = request.rail.views;
  std::uint64_t imagePixels = static_cast<std::uint64_t>(request.width) * request.height;
  try {
    if (request.output.kind == protocol::OutputKind::Quilt) {
      const QuiltGrid grid = request.output.grid
                                 ? QuiltGrid{request.output.grid->cols, request.output.grid->rows}
                                 : defaultQuiltGrid(views);
      // The decoder checked an explicit grid against the pixel limit; the default grid may hold
      // a few more tiles than views, so it is checked here.
      const std::uint64_t pixels =
          static_cast<std::uint64_t>(grid.cols) * grid.rows * request.width * request.height;
      if (pixels > config.limits.maxVolumePixels) {
        throw RequestError(
            protocol::tooLargeError("quilt", pixels, config.limits.maxVolumePixels, "pixels"));
      }
      plan.quilt = makeQuiltLayout(views, request.width, request.height, grid);
      plan.quilt->aspect = protocol::viewAspect(request);  // a device's display aspect
      imagePixels = pixels;
    }
    plan.frame = estimateFrame(limits, plan.options, views, plan.quilt);
    if (request.output.kind == protocol::OutputKind::Native) {
      // The decoder requires the calibration with kind native and bounded screenW x screenH.
      plan.native = request.output.calibration.value();
      const FrameCost read = estimateNative(limits, *plan.native);
      plan.frame.gpuBytes += read.gpuBytes;
      plan.frame.hostBytes += read.hostBytes;
      imagePixels = static_cast<std::uint64_t>(plan.native->screenW) * plan.native->screenH;
    }
  } catch (const Error& e) {
    throw RequestError(rendererError(e));
  }
  plan.messageBytes = imagePixels * encodedBytesPerPixel(request.output.format);
  plan.hostBytes = plan.frame.hostBytes + imagePixels * encodeBytesPerPixel(request.output.format);
  if (plan.frame.gpuBytes > config.gpuBudgetBytes) {
    throw RequestError(
        protocol::tooLargeError("render GPU memory", plan.frame.gpuBytes, config.gpuBudgetBytes,
                                "bytes"));
  }
  if (plan.hostBytes > config.hostBudgetBytes) {
    throw RequestError(
        protocol::tooLargeError("render host memory", plan.hostBytes, config.hostBudgetBytes,
                                "bytes"));
  }
  return plan;
}

}  // namespace epivol::server
