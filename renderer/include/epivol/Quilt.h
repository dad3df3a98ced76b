#pragma once
// The Looking Glass quilt layout: cols x rows tiles, view i at column i % cols and row i / cols
// counted from the bottom, so view 0 (the leftmost camera) is the bottom-left tile. Files are
// stored top-down, so the first tile in memory is view (rows - 1) * cols.
#include <filesystem>
#include <string>
#include <vector>

#include "epivol/Image.h"

namespace epivol {

struct QuiltGrid {
  int cols = 0;
  int rows = 0;
};

struct QuiltLayout {
  int cols = 0;
  int rows = 0;
  int tileWidth = 0;   // = view width
  int tileHeight = 0;  // = view height
  int width = 0;       // cols * tileWidth
  int height = 0;      // rows * tileHeight
  double aspect = 0;   // the display's view aspect (view width / view height)
  int views = 0;

  // Top-left pixel of view i's tile in the stored (top-down) image.
  int tileX(int view) const { return (view % cols) * tileWidth; }
  int tileY(int view) const { return (rows - 1 - view / cols) * tileHeight; }
  // "_qs{cols}x{rows}a{aspect}", aspect with up to 4 significant decimals, e.g. "_qs8x6a0.75".
  std::string suffix() const;
};

// The grid Looking Glass tools use for common view counts (48 -> 8x6, 45 -> 5x9, 72 -> 8x9,
// 66 -> 11x6, 49 -> 7x7); otherwise, among grids with rows <= cols <= 2 rows that hold all
// views, the one with the fewest empty tiles, then the most square (see Quilt.cpp).
QuiltGrid defaultQuiltGrid(int views);

// Throws epivol::Error if the grid cannot hold the views or sizes are not positive.
QuiltLayout makeQuiltLayout(int views, int viewWidth, int viewHeight, QuiltGrid grid);

// Appends the layout suffix before the extension unless the stem already carries a "_qs" suffix.
std::filesystem::path withQuiltSuffix(const std::filesystem::path& path, const QuiltLayout& layout);

// CPU assembly of views (each tileWidth x tileHeight, view 0 leftmost) into a quilt; unused tiles
// are transparent black. Depth is carried when every view has it.
ImageF assembleQuilt(const std::vector<ImageF>& views, const QuiltLayout& layout);

}  // namespace epivol
