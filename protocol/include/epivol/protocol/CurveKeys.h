#pragma once
// CURVE key files, shared by epivold (its key pair, the client keys it admits) and epivol-client
// (its key pair, the server's public key). Text only, no libzmq: keys are the 40-character Z85
// strings ZeroMQ takes; making a key pair and checking that a public key belongs to a secret one
// stay with the socket code. Errors are std::invalid_argument naming the source and the line.
//
// Formats (both written by `epivol-client keygen --out PREFIX`):
//   PREFIX.key  lines "public-key = <Z85>" and "secret-key = <Z85>"; keep it private
//   PREFIX.pub  one public key; several such lines make an `epivold --allow` file
// Blank lines and lines whose first non-blank character is '#' are ignored. A comment cannot
// follow a key on its line because '#' is a Z85 digit.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace epivol::protocol {

inline constexpr std::size_t kCurveKeyChars = 40;  // Z85 of a 32-byte key

// 40 characters, all from the Z85 alphabet.
bool isZ85Key(std::string_view text);

struct CurveKeyPair {
  std::string publicKey;  // Z85
  std::string secretKey;  // Z85
  bool operator==(const CurveKeyPair&) const = default;
};

std::string formatKeyPairFile(const CurveKeyPair& keys);
// `source` (a file name) prefixes error messages.
CurveKeyPair parseKeyPairFile(std::string_view text, std::string_view source);

std::string formatPublicKeyFile(std::string_view publicKey);
// Every key in the text, in order, duplicates kept; empty when the text holds none.
std::vector<std::string> parseKeyList(std::string_view text, std::string_view source);

}  // namespace epivol::protocol
