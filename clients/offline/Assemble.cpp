#include "Assemble.h"

#include <algorithm>
#include <map>
#include <regex>

#include <spdlog/spdlog.h>

#include "Sequence.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Quilt.h"
#include "epivol/QuiltMetadata.h"
#include "CliOptions.h"

namespace fs = std::filesystem;

namespace epivol::assemble {

std::vector<ViewFile> findViews(const std::vector<std::string>& dirs) {
  if (dirs.empty()) throw Error("assemble: give at least one folder of view_NNN files");
  static const std::regex kName("^view_([0-9]{1,6})\\.(png|exr)$");
  std::map<int, std::vector<fs::path>> byIndex;
  for (const std::string& d : dirs) {
    std::error_code ec;
    if (!fs::is_directory(d, ec)) throw Error("assemble: '" + d + "' is not a folder");
    for (const auto& entry : fs::directory_iterator(d)) {
      const std::string name = entry.path().filename().string();
      std::smatch m;
      if (entry.is_regular_file() && std::regex_match(name, m, kName))
        byIndex[std::stoi(m[1].str())].push_back(entry.path());
    }
  }
  std::string duplicates;
  std::vector<ViewFile> files;
  for (auto& [index, paths] : byIndex) {
    std::sort(paths.begin(), paths.end());
    if (paths.size() > 1) {
      duplicates += "\n  view " + std::to_string(index) + ":";
      for (const auto& p : paths) duplicates += " " + p.string();
    }
    files.push_back({index, paths.front()});
  }
  if (!duplicates.empty()) throw Error("assemble: views given more than once:" + duplicates);
  if (files.empty()) throw Error("assemble: no view_NNN.png or view_NNN.exr files in the folders given");
  return files;
}

void checkComplete(const std::vector<ViewFile>& files, int views) {
  std::vector<char> seen(static_cast<std::size_t>(views), 0);
  std::string beyond;
  for (const ViewFile& f : files) {
    if (f.index >= views) beyond += " " + std::to_string(f.index);
    else seen[static_cast<std::size_t>(f.index)] = 1;
  }
  if (!beyond.empty())
    throw Error("assemble: views beyond the " + std::to_string(views) + " expected:" + beyond);
  std::string missing;
  int count = 0;
  for (int i = 0; i < views; ++i) {
    if (seen[static_cast<std::size_t>(i)]) continue;
    if (++count <= 32) missing += " " + std::to_string(i);
  }
  if (count > 0)
    throw Error("assemble: " + std::to_string(count) + " of " + std::to_string(views) +
                " views missing:" + missing + (count > 32 ? " ..." : ""));
}

fs::path run(const Args& a) {
  if (a.quilt.empty()) throw Error("assemble: --quilt FILE is required");
  const std::string ext = fs::path(a.quilt).extension().string();
  if (ext != ".png" && ext != ".exr") throw Error("--quilt: '" + a.quilt + "' must end in .png or .exr");
  const std::vector<ViewFile> files = findViews(a.dirs);
  const int n = a.views ? *a.views : files.back().index + 1;
  if (n < 1) throw Error("--views: must be at least 1");
  checkComplete(files, n);

  // PNG in, PNG out stays in 8-bit: the quilt's bytes are exactly those a single render writes.
  const bool allPng = std::all_of(files.begin(), files.end(),
                                  [](const ViewFile& f) { return f.path.extension() == ".png"; });
  std::vector<Image8> views8;
  std::vector<ImageF> viewsF;
  int w = 0, h = 0;
  for (const ViewFile& f : files) {
    int fw, fh;
    if (allPng && ext == ".png") {
      views8.push_back(decodePng(readFile(f.path)));
      fw = views8.back().width;
      fh = views8.back().height;
    } else {
      viewsF.push_back(readImage(f.path));
      fw = viewsF.back().width;
      fh = viewsF.back().height;
    }
    if (w == 0) {
      w = fw;
      h = fh;
    } else if (fw != w || fh != h) {
      throw Error("assemble: " + f.path.string() + " is " + std::to_string(fw) + "x" +
                  std::to_string(fh) + ", the others " + std::to_string(w) + "x" + std::to_string(h));
    }
  }
  const QuiltGrid grid = a.quiltGrid.empty() ? defaultQuiltGrid(n) : cli::parseGrid("--quilt-grid", a.quiltGrid);
  const QuiltLayout layout = makeQuiltLayout(n, w, h, grid);
  const fs::path out = a.frame ? seq::numberedQuiltPath(a.quilt, *a.frame, layout)
                               : withQuiltSuffix(a.quilt, layout);
  if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
  if (!views8.empty()) {
    Image8 quilt;
    quilt.width = layout.width;
    quilt.height = layout.height;
    quilt.rgba.assign(static_cast<std::size_t>(quilt.width) * quilt.height * 4, 0);
    for (int v = 0; v < n; ++v) {
      const Image8& src = views8[static_cast<std::size_t>(v)];
      for (int y = 0; y < h; ++y)
        std::copy_n(src.pixel(0, y), static_cast<std::size_t>(w) * 4,
                    quilt.pixel(layout.tileX(v), layout.tileY(v) + y));
    }
    writeFileAtomic(out, encodePng(quilt));
    writeFileAtomic(quiltSidecarPath(out), quiltSidecarJson(quiltMetadata(layout)));
  } else {
    writeQuilt(out, assembleQuilt(viewsF, layout), quiltMetadata(layout), a.depth);
  }
  if (!a.quiet)
    spdlog::info("assembled {} views of {}x{} into {} ({}x{} tiles)", n, w, h, out.string(),
                 layout.cols, layout.rows);
  return out;
}

}  // namespace epivol::assemble
