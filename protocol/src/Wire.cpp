#include "Wire.h"

#include <algorithm>
#include <set>
#include <stdexcept>

namespace epivol::protocol::detail {
namespace {

// Deepest legitimate header: header > rail > center array, or header > scenes > scene. The bound
// keeps hostile nesting cheap without refusing any extension a later version might add.
constexpr std::size_t kMaxDepth = 16;

// Byte offset of the first byte that is not part of a well-formed UTF-8 sequence (RFC 3629: no
// overlong forms, no surrogates, nothing above U+10FFFF), or empty when the text is valid.
std::optional<std::size_t> firstInvalidUtf8(std::string_view text) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(text.data());
  std::size_t i = 0;
  while (i < text.size()) {
    const unsigned char lead = bytes[i];
    if (lead < 0x80) {
      ++i;
      continue;
    }
    std::size_t length = 0;
    std::uint32_t codePoint = 0;
    std::uint32_t smallest = 0;
    if ((lead & 0xE0) == 0xC0) {
      length = 2, codePoint = lead & 0x1F, smallest = 0x80;
    } else if ((lead & 0xF0) == 0xE0) {
      length = 3, codePoint = lead & 0x0F, smallest = 0x800;
    } else if ((lead & 0xF8) == 0xF0) {
      length = 4, codePoint = lead & 0x07, smallest = 0x10000;
    } else {
      return i;
    }
    if (text.size() - i < length) return i;
    for (std::size_t k = 1; k < length; ++k) {
      const unsigned char next = bytes[i + k];
      if ((next & 0xC0) != 0x80) return i;
      codePoint = (codePoint << 6) | (next & 0x3F);
    }
    if (codePoint < smallest || codePoint > 0x10FFFF ||
        (codePoint >= 0xD800 && codePoint <= 0xDFFF)) {
      return i;
    }
    i += length;
  }
  return std::nullopt;
}

std::size_t codePoints(std::string_view text) {
  const auto isLead = [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; };
  return static_cast<std::size_t>(std::count_if(text.begin(), text.end(), isLead));
}

std::string joinPath(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

// Strict JSON: valid syntax, no duplicate keys (nlohmann would keep the last one silently while
// other parsers keep the first, so a proxy and the server could read different requests), and
// bounded nesting. Input is already known to be valid UTF-8.
Json parseStrict(std::string_view text) {
  std::vector<std::set<std::string>> open;  // keys seen, one set per open object or array
  auto onEvent = [&](int, Json::parse_event_t event, Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
      case Json::parse_event_t::array_start:
        if (open.size() >= kMaxDepth) {
          fail(ErrorCode::BadRequest,
               "header nests deeper than " + std::to_string(kMaxDepth) + " levels");
        }
        open.emplace_back();
        break;
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end: open.pop_back(); break;
      case Json::parse_event_t::key:
        if (!open.back().insert(parsed.get<std::string>()).second) {
          fail(ErrorCode::BadRequest,
               "header repeats the key \"" + clipUtf8(parsed.get<std::string>(), 64) + "\"");
        }
        break;
      case Json::parse_event_t::value: break;
    }
    return true;
  };
  try {
    return Json::parse(text.begin(), text.end(), onEvent);
  } catch (const Json::parse_error& error) {
    // The byte offset only: nlohmann's text echoes the token, which may be most of the header.
    fail(ErrorCode::BadRequest,
         "header is not valid JSON: syntax error at byte " + std::to_string(error.byte));
  } catch (const Json::out_of_range&) {
    // A literal beyond the double range (1e400): the lexer refuses to turn it into infinity, so
    // every number the readers see is finite.
    fail(ErrorCode::BadRequest, "header is not valid JSON: a number is beyond the double range");
  }
}

}  // namespace

std::string describe(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::boolean: return value.get<bool>() ? "true" : "false";
    case Json::value_t::number_float:
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned: return value.dump();
    case Json::value_t::string: return "a string";
    case Json::value_t::array: return "an array of " + std::to_string(value.size());
    case Json::value_t::object: return "an object";
    default: return "an unsupported value";
  }
}

void badField(const Field& field, std::string_view expected) {
  fail(ErrorCode::BadRequest, field.path + " must be " + std::string(expected) + ", got " +
                                  describe(field.json));
}

void fail(ErrorCode code, std::string message) { fail(makeError(code, std::move(message))); }
void fail(ErrorInfo error) { throw DecodeFailure{std::move(error)}; }

bool isValidUtf8(std::string_view text) { return !firstInvalidUtf8(text); }

std::string clipUtf8(std::string_view text, std::size_t maxBytes) {
  if (text.size() <= maxBytes) return std::string(text);
  std::size_t cut = maxBytes;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return std::string(text.substr(0, cut));
}

std::optional<std::string> nameProblem(std::string_view value, std::size_t maxChars) {
  if (value.empty()) return "must not be empty";
  if (!isValidUtf8(value)) return "must be valid UTF-8";
  if (const std::size_t chars = codePoints(value); chars > maxChars) {
    return "has " + std::to_string(chars) + " characters, at most " + std::to_string(maxChars) +
           " allowed";
  }
  if (std::any_of(value.begin(), value.end(), [](char c) {
        const auto byte = static_cast<unsigned char>(c);
        return byte < 0x20 || byte == 0x7F;
      })) {
    return "must not contain control characters";
  }
  return std::nullopt;
}

Json readHeader(const Frames& frames) {
  if (frames.empty()) {
    fail(ErrorCode::BadRequest, "empty message: frame 0 must be the 4 bytes " +
                                    std::string(kMagic));
  }
  const Frame& magic = frames[0];
  const std::string_view magicText(reinterpret_cast<const char*>(magic.data()), magic.size());
  if (magicText != kMagic) {
    // "EPV" + another digit is a peer speaking another version of this protocol; anything else
    // is not this protocol at all.
    if (magicText.size() == kMagic.size() && magicText.starts_with("EPV") && magic[3] >= '0' &&
        magic[3] <= '9') {
      fail(ErrorCode::UnsupportedVersion, "protocol " + std::string(magicText) +
                                              " is not supported; this peer speaks " +
                                              std::string(kMagic));
    }
    fail(ErrorCode::BadRequest, "frame 0 must be the 4 bytes " + std::string(kMagic));
  }
  if (frames.size() < 2) fail(ErrorCode::BadRequest, "missing header frame 1");
  const Frame& header = frames[1];
  if (header.size() > kMaxHeaderBytes) {
    fail(tooLargeError("header", header.size(), kMaxHeaderBytes, "bytes"));
  }
  if (header.empty()) fail(ErrorCode::BadRequest, "header frame is empty");
  const std::string_view text(reinterpret_cast<const char*>(header.data()), header.size());
  if (const auto offset = firstInvalidUtf8(text)) {
    fail(ErrorCode::BadRequest, "header is not valid UTF-8 at byte " + std::to_string(*offset));
  }
  Json json = parseStrict(text);
  if (!json.is_object()) {
    fail(ErrorCode::BadRequest, "header must be a JSON object, got " + describe(json));
  }
  return json;
}

std::optional<std::string> payloadProblem(std::string_view what, PayloadRule rule, bool present,
                                          std::size_t bytes) {
  if (rule == PayloadRule::None && present) return std::string(what) + " takes no payload";
  if (rule == PayloadRule::Required && bytes == 0) {
    return std::string(what) + " needs a payload";
  }
  return std::nullopt;
}

std::size_t payloadBytes(const Frames& frames) {
  std::size_t total = 0;  // cannot wrap: every frame is already in memory
  for (std::size_t i = 2; i < frames.size(); ++i) total += frames[i].size();
  return total;
}

void checkPayloadSize(const Frames& frames, std::uint64_t maxTotal) {
  for (std::size_t i = 2; i < frames.size(); ++i) {
    if (frames[i].size() > kMaxFrameBytes) {
      fail(tooLargeError("payload frame " + std::to_string(i), frames[i].size(), kMaxFrameBytes,
                         "bytes"));
    }
  }
  if (const std::size_t total = payloadBytes(frames); total > maxTotal) {
    fail(tooLargeError("payload", total, maxTotal, "bytes"));
  }
}

Payload joinPayload(const Frames& frames, std::size_t totalBytes) {
  Payload payload;
  payload.reserve(totalBytes);
  for (std::size_t i = 2; i < frames.size(); ++i) {
    payload.insert(payload.end(), frames[i].begin(), frames[i].end());
  }
  return payload;
}

Frames makeFrames(const Json& header, std::span<const std::uint8_t> payload,
                  std::size_t maxFrameBytes) {
  if (maxFrameBytes == 0 || maxFrameBytes > kMaxFrameBytes) {
    throw std::invalid_argument("encode: maxFrameBytes " + std::to_string(maxFrameBytes) +
                                " is outside 1.." + std::to_string(kMaxFrameBytes));
  }
  // Replace, not throw, on invalid UTF-8: a server string such as a driver's GL_RENDERER must not
  // turn a reply into an exception.
  const std::string text = header.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (text.size() > kMaxHeaderBytes) {
    throw std::length_error("encode: header is " + std::to_string(text.size()) +
                            " bytes, limit " + std::to_string(kMaxHeaderBytes));
  }
  Frames frames;
  frames.reserve(2 + (payload.size() + maxFrameBytes - 1) / maxFrameBytes);
  frames.emplace_back(kMagic.begin(), kMagic.end());
  frames.emplace_back(text.begin(), text.end());
  for (std::size_t offset = 0; offset < payload.size(); offset += maxFrameBytes) {
    const auto chunk = payload.subspan(offset, std::min(maxFrameBytes, payload.size() - offset));
    frames.emplace_back(chunk.begin(), chunk.end());
  }
  return frames;
}

ObjectReader::ObjectReader(const Field& field) : object_(field.json), path_(field.path) {
  if (!object_.is_object()) badField(field, "an object");
}

Field ObjectReader::value(std::string_view key) {
  read_.emplace_back(key);
  const auto it = object_.find(key);
  if (it == object_.end()) fail(ErrorCode::BadRequest, "missing field " + path(key));
  return Field{*it, path(key)};  // null included: the type check names it as a wrong value
}

std::optional<Field> ObjectReader::find(std::string_view key) {
  read_.emplace_back(key);
  const auto it = object_.find(key);
  if (it == object_.end() || it->is_null()) return std::nullopt;
  return Field{*it, path(key)};
}

bool ObjectReader::has(std::string_view key) {
  read_.emplace_back(key);
  const auto it = object_.find(key);
  return it != object_.end() && !it->is_null();
}

std::string ObjectReader::path(std::string_view key) const { return joinPath(path_, key); }

void ObjectReader::rejectUnread() const {
  for (const auto& [key, value] : object_.items()) {
    if (std::find(read_.begin(), read_.end(), key) == read_.end()) {
      fail(ErrorCode::BadRequest, "unknown field " + clipUtf8(path(key), 128));
    }
  }
}

std::string asString(const Field& field) {
  if (!field.json.is_string()) badField(field, "a string");
  return field.json.get<std::string>();
}

std::string asName(const Field& field, std::size_t maxChars) {
  std::string value = asString(field);
  if (auto problem = nameProblem(value, maxChars)) {
    fail(ErrorCode::BadRequest, field.path + " " + *problem);
  }
  return value;
}

std::int64_t asInteger(const Field& field, std::int64_t min, std::int64_t max) {
  const Json& json = field.json;
  // Floats are refused even when integral (48.0): a client sending them has a type bug.
  const bool inRange =
      (json.is_number_unsigned() && json.get<std::uint64_t>() <= static_cast<std::uint64_t>(max) &&
       static_cast<std::int64_t>(json.get<std::uint64_t>()) >= min) ||
      (json.is_number_integer() && !json.is_number_unsigned() && json.get<std::int64_t>() >= min &&
       json.get<std::int64_t>() <= max);
  if (!inRange) {
    badField(field, "an integer in " + std::to_string(min) + ".." + std::to_string(max));
  }
  return json.get<std::int64_t>();
}

std::uint64_t asUnsigned(const Field& field) {
  if (field.json.is_number_unsigned()) return field.json.get<std::uint64_t>();
  // nlohmann stores non-negative literals as unsigned, so a signed integer here is negative.
  badField(field, "a non-negative integer");
}

double asNumber(const Field& field) {
  // Finite by construction: JSON has no NaN or infinity and parseStrict refuses overflow.
  if (!field.json.is_number()) badField(field, "a finite number");
  return field.json.get<double>();
}

bool asBool(const Field& field) {
  if (!field.json.is_boolean()) badField(field, "true or false");
  return field.json.get<bool>();
}

Vec3 asVec3(const Field& field) {
  if (!field.json.is_array() || field.json.size() != 3) {
    badField(field, "an array of 3 finite numbers");
  }
  Vec3 out{};
  for (std::size_t i = 0; i < 3; ++i) {
    out[i] = asNumber({field.json[i], field.path + "[" + std::to_string(i) + "]"});
  }
  return out;
}

std::vector<std::int64_t> asIntegers(const Field& field, std::size_t count, std::int64_t min,
                                     std::int64_t max) {
  if (!field.json.is_array() || field.json.size() != count) {
    badField(field, "an array of " + std::to_string(count) + " integers");
  }
  std::vector<std::int64_t> out;
  for (std::size_t i = 0; i < count; ++i) {
    out.push_back(asInteger({field.json[i], field.path + "[" + std::to_string(i) + "]"}, min, max));
  }
  return out;
}

Json toJson(const Vec3& value) { return Json::array({value[0], value[1], value[2]}); }

std::uint64_t saturatingMul(std::uint64_t a, std::uint64_t b) {
  std::uint64_t product = 0;
  return __builtin_mul_overflow(a, b, &product) ? std::numeric_limits<std::uint64_t>::max()
                                                : product;
}

}  // namespace epivol::protocol::detail
