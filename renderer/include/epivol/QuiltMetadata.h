#pragma once
// What a quilt says about itself, in the three places Looking Glass tools look: the file name's
// `_qs{cols}x{rows}a{aspect}` suffix, a sidecar JSON next to the file (the fields of a Looking
// Glass playlist item: quilt_settings {viewX, viewY, viewTotal, aspect, invertViews}, focus,
// zoom), and, for EXR quilts, the same fields as header attributes. docs/DEVICES.md has the
// formats.
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "epivol/Image.h"
#include "epivol/Quilt.h"

namespace epivol {

struct QuiltMetadata {
  int viewX = 0;      // columns
  int viewY = 0;      // rows
  int viewTotal = 0;  // views (<= viewX * viewY)
  double aspect = 0;  // the display's width / height
  bool invertViews = false;  // false: view 0 (leftmost camera) is the bottom-left tile
  // The playlist's refocus (a shift of the zero-parallax plane the player applies, 0 = as
  // rendered) and zoom (1 = as rendered). Epivol renders its focus into the views.
  double focus = 0;
  double zoom = 1;
  bool operator==(const QuiltMetadata&) const = default;
};

QuiltMetadata quiltMetadata(const QuiltLayout& layout);

// The suffix of a file name ("atrium_qs8x6a0.75.png" -> 8, 6, 48 views, 0.75); nullopt without
// one. The name cannot say how many tiles are empty, so viewTotal = viewX * viewY.
std::optional<QuiltMetadata> parseQuiltSuffix(const std::filesystem::path& path);

// The sidecar next to a quilt: the same stem, extension .json ("atrium_qs8x6a0.75.json").
std::filesystem::path quiltSidecarPath(const std::filesystem::path& quilt);
std::string quiltSidecarJson(const QuiltMetadata& metadata);
// Throws epivol::Error (BadInput) naming `what` and the field on malformed JSON.
QuiltMetadata parseQuiltSidecar(std::string_view json, const std::string& what);

// EXR header attributes of the metadata (quilt_settings.viewX ... focus, zoom) in an EXR file;
// nullopt when the file has none. Throws epivol::Error on a file that is not EXR.
std::optional<QuiltMetadata> readExrQuiltMetadata(std::span<const std::uint8_t> exr);

// Writes a quilt image (PNG or EXR by extension; EXR with the metadata attributes and Z when
// withDepth) and its sidecar, each atomically.
void writeQuilt(const std::filesystem::path& path, const ImageF& image,
                const QuiltMetadata& metadata, bool withDepth);

}  // namespace epivol
