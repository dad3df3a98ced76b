#pragma once
// Sequences for the offline CLI: camera paths from JSON, glTF animation time, frame and view
// ranges, numbered output names, and the completeness check behind --resume. No GL here, so
// all of it is unit-tested without a context and shared with `epivol farm`.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>

#include "epivol/Quilt.h"
#include "epivol/Scene.h"

namespace epivol::seq {

// One keyframe of a camera path; focus and baseline are optional per keyframe.
struct Keyframe {
  int frame = 0;
  glm::dvec3 camera{0}, target{0};
  std::optional<double> focus, baseline;
};

// {"keyframes": [{"frame": 0, "camera": [x,y,z], "target": [x,y,z], "focus": D,
// "baseline": B}, ...]}: frames strictly increasing and >= 0, at least one keyframe.
struct CameraPath {
  std::vector<Keyframe> keys;
  int first() const { return keys.front().frame; }
  int last() const { return keys.back().frame; }
};
// Throws epivol::Error naming `name` and the problem (bad JSON, missing or mistyped field,
// non-finite number, frames out of order, camera == target).
CameraPath parseCameraPath(const std::string& text, const std::string& name);
CameraPath loadCameraPath(const std::filesystem::path& path);

// The camera at `frame`: linear between the keyframes around it. Focus and baseline
// interpolate between the nearest keyframes that give them and hold beyond them; none when no
// keyframe gives them.
struct CameraPose {
  glm::dvec3 camera{0}, target{0};
  std::optional<double> focus, baseline;
};
CameraPose poseAt(const CameraPath& path, int frame);

// Inclusive range "A:B" (or "A" for one), 0 <= A <= B; the error names the flag.
struct Range {
  int first = 0, last = 0;
  int count() const { return last - first + 1; }
  bool contains(int i) const { return i >= first && i <= last; }
};
Range parseRange(const std::string& flag, const std::string& text);

// Flags of `epivol render` for sequences and partial renders.
struct SequenceFlags {
  std::string sequence;      // camera path JSON
  std::string animation;     // glTF animation name ("" = the first) when --animation is given
  CLI::Option* animationOption = nullptr;
  double fps = 30;
  std::string frameRange, viewRange;
  bool resume = false;
  bool animated() const { return animationOption && animationOption->count() > 0; }
  bool isSequence() const { return !sequence.empty() || animated(); }
};
void addSequenceFlags(CLI::App& app, SequenceFlags& flags);

// The frames a sequence covers: the camera path's first to last keyframe; without a path,
// the animation's frames 0 .. floor(end * fps). Throws epivol::Error when neither is given.
Range sequenceFrames(const std::optional<CameraPath>& path, const Animation* animation, double fps);

// "0012" (four digits, more when the number needs them).
std::string frameTag(int frame);
// out/seq.png -> out/seq_0012_qs8x6a0.75.png (the frame goes before an existing _qs suffix).
std::filesystem::path numberedQuiltPath(const std::filesystem::path& quilt, int frame,
                                        const QuiltLayout& layout);
// DIR/view_007.png, or DIR/0012/view_007.png for a frame of a sequence.
std::filesystem::path viewPath(const std::filesystem::path& dir, std::optional<int> frame, int view,
                               const std::string& extension = ".png");

// Whether an output file is there and whole: non-empty, a PNG that ends with its IEND chunk or
// an EXR with its magic number. Writes are atomic, so this only guards against files that did
// not come from us (or a disk that lost data).
bool outputComplete(const std::filesystem::path& path);

// Frames per second and time left, from the frames done so far in this run.
class FrameProgress {
 public:
  FrameProgress(int total, bool enabled);
  // After each frame, rendered or skipped; `rendered` frames count towards the rate.
  void step(int frame, bool rendered);
  double framesPerSecond() const;

 private:
  int total_, done_ = 0, rendered_ = 0;
  bool enabled_, tty_;
  double start_, lastPrint_ = -1e9, renderSeconds_ = 0, lastStep_;
};

}  // namespace epivol::seq
