#pragma once
// `epivol assemble`: joins folders of view_NNN.png / view_NNN.exr files (numbered by their index
// on the full rail, as --view-range writes them) into one quilt, after checking that every view
// 0..N-1 is there exactly once and that all have one size.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace epivol::assemble {

struct Args {
  std::vector<std::string> dirs;
  std::string quilt;               // output; the _qs suffix is appended when absent
  std::string quiltGrid;           // "CxR"; default from the view count
  std::optional<int> views;        // expected N; default: highest index + 1
  std::optional<int> frame;        // number the output like a sequence frame
  bool depth = false;              // EXR output: keep Z when every view has it
  bool quiet = false;
};

// One view file found in a folder.
struct ViewFile {
  int index = 0;
  std::filesystem::path path;
};
// The view files of `dirs`, sorted by index; throws epivol::Error naming every duplicate (the
// same index twice, in two folders or as .png and .exr) and, with `views`, indices out of range.
std::vector<ViewFile> findViews(const std::vector<std::string>& dirs);
// Throws epivol::Error listing the missing indices of 0..views-1.
void checkComplete(const std::vector<ViewFile>& files, int views);

// Returns the path written.
std::filesystem::path run(const Args& args);

}  // namespace epivol::assemble
