#include "epivol/protocol/Messages.h"

#include <stdexcept>

#include "Wire.h"
#include "epivol/protocol/Devices.h"

namespace epivol::protocol {
namespace {

template <class Enum>
std::string_view nameOf(std::span<const detail::NameEntry<Enum>> table, Enum value) {
  for (const auto& entry : table) {
    if (entry.value == value) return entry.name;
  }
  throw std::invalid_argument("wireName: enum value " + std::to_string(static_cast<int>(value)) +
                              " has no wire name");
}

}  // namespace

std::string_view wireName(Pipeline value) {
  return nameOf<Pipeline>(detail::kPipelineNames, value);
}
std::string_view wireName(OutputKind value) {
  return nameOf<OutputKind>(detail::kOutputKindNames, value);
}
std::string_view wireName(ImageFormat value) {
  return nameOf<ImageFormat>(detail::kImageFormatNames, value);
}
std::optional<Pipeline> parsePipeline(std::string_view name) {
  return detail::findByName<Pipeline>(detail::kPipelineNames, name);
}
std::optional<OutputKind> parseOutputKind(std::string_view name) {
  return detail::findByName<OutputKind>(detail::kOutputKindNames, name);
}
std::optional<ImageFormat> parseImageFormat(std::string_view name) {
  return detail::findByName<ImageFormat>(detail::kImageFormatNames, name);
}

std::string_view wireName(Interpolator value) {
  return nameOf<Interpolator>(detail::kInterpolatorNames, value);
}
std::string_view wireName(Acquisition value) {
  return nameOf<Acquisition>(detail::kAcquisitionNames, value);
}
std::optional<Interpolator> parseInterpolator(std::string_view name) {
  return detail::findByName<Interpolator>(detail::kInterpolatorNames, name);
}
std::optional<Acquisition> parseAcquisition(std::string_view name) {
  return detail::findByName<Acquisition>(detail::kAcquisitionNames, name);
}
std::string_view wireName(Heuristic value) { return nameOf<Heuristic>(detail::kHeuristicNames, value); }
std::optional<Heuristic> parseHeuristic(std::string_view name) {
  return detail::findByName<Heuristic>(detail::kHeuristicNames, name);
}
std::string_view wireName(SpecMode value) { return nameOf<SpecMode>(detail::kSpecModeNames, value); }
std::optional<SpecMode> parseSpecMode(std::string_view name) {
  return detail::findByName<SpecMode>(detail::kSpecModeNames, name);
}
std::string_view wireName(Coverage value) { return nameOf<Coverage>(detail::kCoverageNames, value); }
std::optional<Coverage> parseCoverage(std::string_view name) {
  return detail::findByName<Coverage>(detail::kCoverageNames, name);
}
std::string_view wireName(Shading value) { return nameOf<Shading>(detail::kShadingNames, value); }
std::optional<Shading> parseShading(std::string_view name) {
  return detail::findByName<Shading>(detail::kShadingNames, name);
}

double viewAspect(const RenderRequest& request) {
  if (request.device) {
    if (const DevicePreset* preset = findDevice(*request.device)) return preset->aspect;
  }
  return static_cast<double>(request.width) / request.height;
}

std::string_view messageType(const Request& request) {
  return std::visit([](const auto& message) { return message.kType; }, request);
}

std::string_view messageType(const Reply& reply) {
  return std::visit([](const auto& message) { return message.kType; }, reply);
}

bool isFinal(const Reply& reply) {
  return !std::holds_alternative<AcceptedReply>(reply) &&
         !std::holds_alternative<SliceReply>(reply) && !std::holds_alternative<QuiltReply>(reply) &&
         !std::holds_alternative<NativeReply>(reply);
}

}  // namespace epivol::protocol
