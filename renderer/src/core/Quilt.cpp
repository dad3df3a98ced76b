#include "epivol/Quilt.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <regex>
#include <string>

#include "epivol/Error.h"

namespace epivol {
namespace {

void require(bool ok, const char* function, const std::string& what) {
  if (!ok) throw Error(std::string(function) + ": " + what, ErrorKind::BadInput);
}

// Looking Glass's own presets; 45 and 72 are portrait grids (cols < rows).
struct Preset {
  int views;
  QuiltGrid grid;
};
constexpr Preset kPresets[] = {
    {48, {8, 6}}, {45, {5, 9}}, {72, {8, 9}}, {66, {11, 6}}, {49, {7, 7}},
};

}  // namespace

std::string QuiltLayout::suffix() const {
  // to_chars, unlike printf, ignores the locale: the name must read "0.75" everywhere.
  char text[64];
  const auto [end, ec] =
      std::to_chars(text, text + sizeof text, aspect, std::chars_format::fixed, 4);
  require(ec == std::errc{} && std::isfinite(aspect) && aspect > 0, "QuiltLayout::suffix",
          "aspect must be positive and finite (got " + std::to_string(aspect) + ")");
  std::string a(text, end);
  if (a.find('.') != std::string::npos) {
    a.erase(a.find_last_not_of('0') + 1);
    if (a.back() == '.') a.pop_back();
  }
  return "_qs" + std::to_string(cols) + "x" + std::to_string(rows) + "a" + a;
}

QuiltGrid defaultQuiltGrid(int views) {
  require(views >= 1, "defaultQuiltGrid",
          "views must be at least 1 (got " + std::to_string(views) + ")");
  for (const Preset& p : kPresets)
    if (p.views == views) return p.grid;

  // Other counts: among grids with rows <= cols <= 2 rows that hold every view (a long strip
  // of tiles wastes the square-ish texture displays expect), the fewest empty tiles wins, then
  // the most square. For a row count the fewest columns is ceil(views / rows). So 47 -> 8x6,
  // 32 -> 8x4, 10 -> 4x3, 13 -> 5x3, 3 -> 2x2, 2 -> 2x1.
  QuiltGrid best{0, 0};
  auto emptyTiles = [views](QuiltGrid g) { return std::int64_t{g.cols} * g.rows - views; };
  for (int rows = 1;; ++rows) {
    const QuiltGrid g{views / rows + (views % rows != 0), rows};
    if (g.cols < g.rows) break;
    if (g.cols > 2 * g.rows) continue;
    if (best.rows == 0 || emptyTiles(g) < emptyTiles(best) ||
        (emptyTiles(g) == emptyTiles(best) && g.cols - g.rows < best.cols - best.rows))
      best = g;
  }
  return best;
}

QuiltLayout makeQuiltLayout(int views, int viewWidth, int viewHeight, QuiltGrid grid) {
  const char* fn = "makeQuiltLayout";
  require(views >= 1, fn, "views must be at least 1 (got " + std::to_string(views) + ")");
  require(viewWidth > 0, fn, "view width must be positive (got " + std::to_string(viewWidth) + ")");
  require(viewHeight > 0, fn,
          "view height must be positive (got " + std::to_string(viewHeight) + ")");
  require(grid.cols > 0, fn,
          "grid columns must be positive (got " + std::to_string(grid.cols) + ")");
  require(grid.rows > 0, fn, "grid rows must be positive (got " + std::to_string(grid.rows) + ")");
  const std::string gridText = std::to_string(grid.cols) + "x" + std::to_string(grid.rows);
  require(std::int64_t{grid.cols} * grid.rows >= views, fn,
          "a " + gridText + " grid cannot hold " + std::to_string(views) + " views");
  constexpr std::int64_t kMaxInt = std::numeric_limits<int>::max();
  require(std::int64_t{grid.cols} * viewWidth <= kMaxInt &&
              std::int64_t{grid.rows} * viewHeight <= kMaxInt,
          fn,
          "a " + gridText + " quilt of " + std::to_string(viewWidth) + "x" +
              std::to_string(viewHeight) + " views is too large");

  QuiltLayout layout;
  layout.cols = grid.cols;
  layout.rows = grid.rows;
  layout.tileWidth = viewWidth;
  layout.tileHeight = viewHeight;
  layout.width = grid.cols * viewWidth;
  layout.height = grid.rows * viewHeight;
  layout.aspect = static_cast<double>(viewWidth) / viewHeight;
  layout.views = views;
  return layout;
}

std::filesystem::path withQuiltSuffix(const std::filesystem::path& path,
                                      const QuiltLayout& layout) {
  require(path.has_filename(), "withQuiltSuffix", "'" + path.string() + "' has no file name");
  static const std::regex kSuffix("_qs[0-9]+x[0-9]+a");
  const std::string stem = path.stem().string();
  if (std::regex_search(stem, kSuffix)) return path;
  return path.parent_path() / (stem + layout.suffix() + path.extension().string());
}

ImageF assembleQuilt(const std::vector<ImageF>& views, const QuiltLayout& layout) {
  const char* fn = "assembleQuilt";
  require(layout.cols > 0 && layout.rows > 0 && layout.tileWidth > 0 && layout.tileHeight > 0, fn,
          "layout has no tiles (use makeQuiltLayout)");
  // A larger quilt would need the padding on the top, which tileY does not model.
  require(layout.width == layout.cols * layout.tileWidth &&
              layout.height == layout.rows * layout.tileHeight,
          fn,
          "layout size " + std::to_string(layout.width) + "x" + std::to_string(layout.height) +
              " is not cols*tileWidth x rows*tileHeight");
  require(layout.views <= layout.cols * layout.rows, fn, "layout has more views than tiles");
  require(
      static_cast<int>(views.size()) == layout.views, fn,
      "got " + std::to_string(views.size()) + " views, layout has " + std::to_string(layout.views));

  const std::size_t tilePixels = static_cast<std::size_t>(layout.tileWidth) * layout.tileHeight;
  bool allDepth = !views.empty();
  for (std::size_t i = 0; i < views.size(); ++i) {
    const ImageF& v = views[i];
    require(v.width == layout.tileWidth && v.height == layout.tileHeight &&
                v.rgba.size() == tilePixels * 4,
            fn,
            "view " + std::to_string(i) + " is " + std::to_string(v.width) + "x" +
                std::to_string(v.height) + ", tiles are " + std::to_string(layout.tileWidth) + "x" +
                std::to_string(layout.tileHeight));
    require(!v.hasDepth() || v.depth.size() == tilePixels, fn,
            "view " + std::to_string(i) + " has a depth plane of the wrong size");
    allDepth = allDepth && v.hasDepth();
  }

  ImageF quilt;
  quilt.width = layout.width;
  quilt.height = layout.height;
  const std::size_t quiltPixels = static_cast<std::size_t>(quilt.width) * quilt.height;
  quilt.rgba.assign(quiltPixels * 4, 0.0f);
  if (allDepth) quilt.depth.assign(quiltPixels, std::numeric_limits<float>::infinity());

  const std::size_t rowFloats = static_cast<std::size_t>(layout.tileWidth) * 4;
  for (int i = 0; i < layout.views; ++i) {
    const ImageF& v = views[static_cast<std::size_t>(i)];
    const int x0 = layout.tileX(i);
    const int y0 = layout.tileY(i);
    // Views are top-down like the quilt, so each tile row copies straight across.
    for (int y = 0; y < layout.tileHeight; ++y) {
      std::copy_n(v.pixel(0, y), rowFloats, quilt.pixel(x0, y0 + y));
      if (allDepth)
        std::copy_n(v.depth.data() + static_cast<std::size_t>(y) * layout.tileWidth,
                    layout.tileWidth,
                    quilt.depth.data() + static_cast<std::size_t>(y0 + y) * quilt.width + x0);
    }
  }
  return quilt;
}

}  // namespace epivol
