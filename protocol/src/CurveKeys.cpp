#include "epivol/protocol/CurveKeys.h"

#include <optional>
#include <stdexcept>

namespace epivol::protocol {
namespace {

constexpr std::string_view kZ85Digits =
    "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";

std::string_view trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t\r");
  return text.substr(first, last - first + 1);
}

[[noreturn]] void fail(std::string_view source, std::size_t line, const std::string& what) {
  throw std::invalid_argument(std::string(source) + ":" + std::to_string(line) + ": " + what);
}

std::string checkedKey(std::string_view text, std::string_view source, std::size_t line) {
  if (!isZ85Key(text)) {
    fail(source, line,
         "expected a " + std::to_string(kCurveKeyChars) + "-character Z85 CURVE key, got " +
             std::to_string(text.size()) + " characters");
  }
  return std::string(text);
}

// Calls visit(line number, trimmed text) for every line that is neither blank nor a comment.
template <class Visit>
void forEachLine(std::string_view text, Visit&& visit) {
  std::size_t number = 0;
  while (!text.empty()) {
    ++number;
    const auto end = text.find('\n');
    const std::string_view line = trim(text.substr(0, end));
    text = end == std::string_view::npos ? std::string_view{} : text.substr(end + 1);
    if (!line.empty() && line.front() != '#') visit(number, line);
  }
}

}  // namespace

bool isZ85Key(std::string_view text) {
  return text.size() == kCurveKeyChars &&
         text.find_first_not_of(kZ85Digits) == std::string_view::npos;
}

std::string formatKeyPairFile(const CurveKeyPair& keys) {
  return "# epivol CURVE key pair (epivol-client keygen). Keep this file private.\n"
         "public-key = " +
         keys.publicKey + "\n" + "secret-key = " + keys.secretKey + "\n";
}

CurveKeyPair parseKeyPairFile(std::string_view text, std::string_view source) {
  std::optional<std::string> publicKey, secretKey;
  forEachLine(text, [&](std::size_t number, std::string_view line) {
    if (isZ85Key(line)) {
      fail(source, number,
           "a bare key, as in a .pub file; a key pair file has "
           "\"public-key = KEY\" and \"secret-key = KEY\" lines");
    }
    const auto equals = line.find('=');
    const std::string_view name = trim(line.substr(0, equals));
    if (equals == std::string_view::npos || (name != "public-key" && name != "secret-key")) {
      fail(source, number, "expected \"public-key = KEY\" or \"secret-key = KEY\"");
    }
    auto& slot = name == "public-key" ? publicKey : secretKey;
    if (slot) fail(source, number, std::string(name) + " is given twice");
    slot = checkedKey(trim(line.substr(equals + 1)), source, number);
  });
  if (!publicKey || !secretKey) {
    throw std::invalid_argument(std::string(source) + ": needs both public-key and secret-key" +
                                " (a .key file from epivol-client keygen, not a .pub file)");
  }
  return {*publicKey, *secretKey};
}

std::string formatPublicKeyFile(std::string_view publicKey) {
  return "# epivol CURVE public key (epivol-client keygen); one such line per client in "
         "epivold --allow\n" +
         std::string(publicKey) + "\n";
}

std::vector<std::string> parseKeyList(std::string_view text, std::string_view source) {
  std::vector<std::string> keys;
  forEachLine(text, [&](std::size_t number, std::string_view line) {
    keys.push_back(checkedKey(line, source, number));
  });
  return keys;
}

}  // namespace epivol::protocol
