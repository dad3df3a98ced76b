#pragma once
// Image encoding (PNG through stb, EXR through OpenEXR), colour conversion and atomic writes.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "epivol/Image.h"

namespace epivol {

using Bytes = std::vector<std::uint8_t>;

// Linear float -> 8-bit sRGB (IEC 61966-2-1 transfer curve, rounded, clamped); alpha is linear.
Image8 toSrgb8(const ImageF& linear);
// 8-bit sRGB -> linear float.
ImageF fromSrgb8(const Image8& srgb);

// PNG file bytes (8-bit RGBA) and back. decodePng throws epivol::Error on bad data.
Bytes encodePng(const Image8& image);
Image8 decodePng(std::span<const std::uint8_t> bytes);

// EXR file bytes: half-float R, G, B, A (linear), plus a float Z channel when withDepth and the
// image has depth. decodeExr reads any RGBA(Z) EXR back (throws epivol::Error on bad data).
Bytes encodeExr(const ImageF& image, bool withDepth);
// The same with a quilt's metadata as header attributes (QuiltMetadata.h).
struct QuiltMetadata;
Bytes encodeExr(const ImageF& image, bool withDepth, const QuiltMetadata& quilt);
ImageF decodeExr(std::span<const std::uint8_t> bytes);

// Writes the whole file to a temporary next to `path`, then renames it over `path`, so a reader
// never sees a partial file. Throws epivol::Error naming the path on failure.
void writeFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes);
void writeFileAtomic(const std::filesystem::path& path, std::string_view text);
Bytes readFile(const std::filesystem::path& path);

// Convenience: encode by extension (.png -> 8-bit sRGB, .exr -> half linear) and write atomically.
void writeImage(const std::filesystem::path& path, const ImageF& image, bool withDepth = false);
// Reads a .png (converted to linear) or .exr.
ImageF readImage(const std::filesystem::path& path);

}  // namespace epivol
