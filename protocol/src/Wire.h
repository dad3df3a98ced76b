#pragma once
// Internal to epivol_protocol: framing, the strict header parser and the typed field readers that
// the request and reply codecs share. Readers throw DecodeFailure; each public decoder catches
// it once and turns it into its Decoded result.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "epivol/protocol/Codec.h"

namespace epivol::protocol::detail {

// ordered_json keeps fields in the order written, so headers read type, id, then the body, and
// stages_ms keeps pipeline order.
using Json = nlohmann::ordered_json;

inline constexpr std::int64_t kIntMax = std::numeric_limits<std::int32_t>::max();

// The wire names of each enum, in one table per enum; Messages.cpp and asEnum both read these.
template <class Enum>
struct NameEntry {
  Enum value;
  std::string_view name;
};
inline constexpr NameEntry<Pipeline> kPipelineNames[] = {{Pipeline::Deferred, "deferred"},
                                                         {Pipeline::Multiview, "multiview"},
                                                         {Pipeline::Center, "center"},
                                                         {Pipeline::Dual, "dual"},
                                                         {Pipeline::Hierarchical, "hierarchical"}};
inline constexpr NameEntry<OutputKind> kOutputKindNames[] = {{OutputKind::Slices, "slices"},
                                                             {OutputKind::Quilt, "quilt"},
                                                             {OutputKind::Native, "native"}};
inline constexpr NameEntry<ImageFormat> kImageFormatNames[] = {{ImageFormat::Png, "png"},
                                                               {ImageFormat::Exr, "exr"},
                                                               {ImageFormat::Rgba8, "rgba8"}};
inline constexpr NameEntry<Interpolator> kInterpolatorNames[] = {
    {Interpolator::Compute, "compute"}, {Interpolator::Geometry, "geometry"}};
inline constexpr NameEntry<Acquisition> kAcquisitionNames[] = {
    {Acquisition::Auto, "auto"}, {Acquisition::Peel, "peel"}, {Acquisition::SinglePass, "single-pass"}};
inline constexpr NameEntry<Heuristic> kHeuristicNames[] = {{Heuristic::Erosion, "erosion"},
                                                           {Heuristic::Reprojection, "reprojection"}};
inline constexpr NameEntry<SpecMode> kSpecModeNames[] = {{SpecMode::Fragment, "fragment"},
                                                         {SpecMode::Piecewise, "piecewise"}};
inline constexpr NameEntry<Coverage> kCoverageNames[] = {
    {Coverage::Auto, "auto"}, {Coverage::Point, "point"}, {Coverage::Extent, "extent"}};
inline constexpr NameEntry<Shading> kShadingNames[] = {{Shading::Source, "source"},
                                                       {Shading::Resolve, "resolve"}};

template <class Enum>
std::optional<Enum> findByName(std::span<const NameEntry<Enum>> table, std::string_view name) {
  for (const auto& entry : table) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

struct DecodeFailure {
  ErrorInfo error;
};
[[noreturn]] void fail(ErrorCode code, std::string message);
[[noreturn]] void fail(ErrorInfo error);

// ---- UTF-8 and strings ----------------------------------------------------------------------

bool isValidUtf8(std::string_view text);
// At most maxBytes bytes, cut at a code point boundary.
std::string clipUtf8(std::string_view text, std::size_t maxBytes);
// Why `value` is not a valid id or name (1..maxChars code points, valid UTF-8, no control
// characters), or empty when it is one. Shared by the decoders and encodeRequest.
std::optional<std::string> nameProblem(std::string_view value, std::size_t maxChars);

// ---- Frames ---------------------------------------------------------------------------------

// Checks frames 0 and 1 and returns the header: a JSON object, parsed strictly (valid UTF-8,
// no duplicate keys, nesting bounded).
Json readHeader(const Frames& frames);

enum class PayloadRule { None, Required };
// Why the payload breaks the rule, or empty. `present`: the message has payload frames at all.
std::optional<std::string> payloadProblem(std::string_view what, PayloadRule rule, bool present,
                                          std::size_t bytes);
// Frames 2.. summed, without copying.
std::size_t payloadBytes(const Frames& frames);
// TOO_LARGE unless every payload frame fits kMaxFrameBytes and their sum fits maxTotal.
void checkPayloadSize(const Frames& frames, std::uint64_t maxTotal);
Payload joinPayload(const Frames& frames, std::size_t totalBytes);
// Magic, header, then the payload in frames of at most maxFrameBytes. Throws as Codec.h says.
Frames makeFrames(const Json& header, std::span<const std::uint8_t> payload,
                  std::size_t maxFrameBytes);

// ---- Field readers --------------------------------------------------------------------------

// A JSON value with the dotted path that error messages name it by ("rail.center[1]").
struct Field {
  const Json& json;
  std::string path;
};

class ObjectReader {
 public:
  // Fails unless field.json is an object.
  explicit ObjectReader(const Field& field);

  // The value of `key`, marked as read; fails "missing field ..." when absent.
  Field value(std::string_view key);
  // Optional fields: absent and null both mean "not given".
  std::optional<Field> find(std::string_view key);
  // Whether `key` is given (present and not null); counts as read.
  bool has(std::string_view key);
  std::string path(std::string_view key) const;
  // Requests are strict: fails naming the first field that no reader asked for.
  void rejectUnread() const;

 private:
  const Json& object_;
  std::string path_;
  std::vector<std::string> read_;
};

// What a wrong value was, for "must be X, got Y" messages; never echoes a long string.
std::string describe(const Json& value);
// BAD_REQUEST "<path> must be <expected>, got <describe(value)>".
[[noreturn]] void badField(const Field& field, std::string_view expected);

std::string asString(const Field& field);
std::string asName(const Field& field, std::size_t maxChars);
std::int64_t asInteger(const Field& field, std::int64_t min, std::int64_t max);
std::uint64_t asUnsigned(const Field& field);
double asNumber(const Field& field);  // finite
bool asBool(const Field& field);
Vec3 asVec3(const Field& field);
// A fixed-size array of integers in min..max, e.g. size [W, H].
std::vector<std::int64_t> asIntegers(const Field& field, std::size_t count, std::int64_t min,
                                     std::int64_t max);

// A wire enum by its table; the error lists the names it accepts.
template <class Enum>
Enum asEnum(const Field& field, std::span<const NameEntry<Enum>> table) {
  const std::string name = asString(field);
  if (auto value = findByName(table, name)) return *value;
  std::string expected;
  for (const auto& entry : table) {
    expected += (expected.empty() ? "" : ", ") + std::string(entry.name);
  }
  fail(ErrorCode::BadRequest,
       field.path + " must be one of " + expected + ", got \"" + clipUtf8(name, 64) + "\"");
}

Json toJson(const Vec3& value);

// a * b, saturating at the uint64 maximum, for "needed" sizes that may not fit.
std::uint64_t saturatingMul(std::uint64_t a, std::uint64_t b);

// ---- Dispatch by header type ----------------------------------------------------------------

// Calls read(std::type_identity<T>{}) for the alternative T of Variant whose kType is `type`;
// empty when no alternative has that type. The variant is the one list of message types.
template <class Variant, class Read>
std::optional<Variant> readByType(std::string_view type, Read&& read) {
  std::optional<Variant> out;
  auto tryAlternative = [&]<std::size_t I>(std::integral_constant<std::size_t, I>) {
    using Message = std::variant_alternative_t<I, Variant>;
    if (Message::kType != type) return false;
    out.emplace(std::in_place_index<I>, read(std::type_identity<Message>{}));
    return true;
  };
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    (void)(tryAlternative(std::integral_constant<std::size_t, I>{}) || ...);
  }(std::make_index_sequence<std::variant_size_v<Variant>>{});
  return out;
}

}  // namespace epivol::protocol::detail
