#include "Sequence.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace epivol::seq {
namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double finiteNumber(const json& v, const std::string& who) {
  if (!v.is_number()) throw Error(who + " must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw Error(who + " is not finite");
  return d;
}

glm::dvec3 vec3(const json& v, const std::string& who) {
  if (!v.is_array() || v.size() != 3) throw Error(who + " must be an array of 3 numbers");
  return {finiteNumber(v[0], who), finiteNumber(v[1], who), finiteNumber(v[2], who)};
}

// Linear interpolation of an optional field between the nearest keyframes that have it.
std::optional<double> optionalAt(const CameraPath& path, int frame,
                                 std::optional<double> Keyframe::*field) {
  const Keyframe* before = nullptr;
  const Keyframe* after = nullptr;
  for (const Keyframe& k : path.keys) {
    if (!(k.*field)) continue;
    if (k.frame <= frame) before = &k;
    if (k.frame >= frame && !after) after = &k;
  }
  if (!before && !after) return std::nullopt;
  if (!before) return *(after->*field);
  if (!after || after == before) return *(before->*field);
  const double u = double(frame - before->frame) / double(after->frame - before->frame);
  return *(before->*field) + u * (*(after->*field) - *(before->*field));
}

}  // namespace

CameraPath parseCameraPath(const std::string& text, const std::string& name) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(name + ": not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object() || !j.contains("keyframes") || !j["keyframes"].is_array())
    throw Error(name + ": expected an object with a \"keyframes\" array");
  CameraPath path;
  const json& keys = j["keyframes"];
  if (keys.empty()) throw Error(name + ": \"keyframes\" is empty");
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const json& k = keys[i];
    const std::string who = name + ": keyframe " + std::to_string(i);
    if (!k.is_object()) throw Error(who + " is not an object");
    for (const char* required : {"frame", "camera", "target"})
      if (!k.contains(required)) throw Error(who + " has no \"" + std::string(required) + "\"");
    for (const auto& [key, value] : k.items())
      if (key != "frame" && key != "camera" && key != "target" && key != "focus" && key != "baseline")
        throw Error(who + " has an unknown field \"" + key + "\" (frame, camera, target, focus, baseline)");
    Keyframe kf;
    if (!k["frame"].is_number_integer()) throw Error(who + " \"frame\" must be an integer");
    const long long frame = k["frame"].get<long long>();
    if (frame < 0 || frame > 9999999) throw Error(who + " \"frame\" must be in 0..9999999");
    kf.frame = static_cast<int>(frame);
    kf.camera = vec3(k["camera"], who + " \"camera\"");
    kf.target = vec3(k["target"], who + " \"target\"");
    if (kf.camera == kf.target) throw Error(who + " camera and target are the same point");
    if (k.contains("focus")) {
      kf.focus = finiteNumber(k["focus"], who + " \"focus\"");
      if (*kf.focus <= 0) throw Error(who + " \"focus\" must be positive");
    }
    if (k.contains("baseline")) {
      kf.baseline = finiteNumber(k["baseline"], who + " \"baseline\"");
      if (*kf.baseline < 0) throw Error(who + " \"baseline\" must not be negative");
    }
    if (!path.keys.empty() && kf.frame <= path.keys.back().frame)
      throw Error(who + " frame " + std::to_string(kf.frame) + " does not come after frame " +
                  std::to_string(path.keys.back().frame) + " (frames must increase)");
    path.keys.push_back(kf);
  }
  return path;
}

CameraPath loadCameraPath(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("--sequence: cannot read '" + file.string() + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseCameraPath(ss.str(), file.string());
}

CameraPose poseAt(const CameraPath& path, int frame) {
  const auto& keys = path.keys;
  CameraPose pose;
  std::size_t k = 0;
  while (k + 1 < keys.size() && keys[k + 1].frame <= frame) ++k;
  if (frame <= keys.front().frame || k + 1 == keys.size()) {
    const Keyframe& at = frame <= keys.front().frame ? keys.front() : keys.back();
    pose.camera = at.camera;
    pose.target = at.target;
  } else {
    const Keyframe& a = keys[k];
    const Keyframe& b = keys[k + 1];
    const double u = double(frame - a.frame) / double(b.frame - a.frame);
    pose.camera = glm::mix(a.camera, b.camera, u);
    pose.target = glm::mix(a.target, b.target, u);
  }
  pose.focus = optionalAt(path, frame, &Keyframe::focus);
  pose.baseline = optionalAt(path, frame, &Keyframe::baseline);
  return pose;
}

Range parseRange(const std::string& flag, const std::string& text) {
  auto bad = [&](const std::string& why) {
    return Error(flag + ": expected A:B (inclusive, 0 <= A <= B) or A, got '" + text + "'" +
                 (why.empty() ? "" : ": " + why));
  };
  static const std::regex kRange("^([0-9]{1,7})(?::([0-9]{1,7}))?$");
  std::smatch m;
  if (!std::regex_match(text, m, kRange)) throw bad("");
  Range r;
  r.first = std::stoi(m[1].str());
  r.last = m[2].matched ? std::stoi(m[2].str()) : r.first;
  if (r.last < r.first) throw bad("B is less than A");
  return r;
}

void addSequenceFlags(CLI::App& app, SequenceFlags& f) {
  app.add_option("--sequence", f.sequence,
                 "Camera path JSON {\"keyframes\": [{\"frame\", \"camera\", \"target\", \"focus\"?, "
                 "\"baseline\"?}]}: renders every frame from the first keyframe to the last, "
                 "linear between keyframes");
  f.animationOption =
      app.add_option("--animation", f.animation,
                     "Play the scene's glTF node animation NAME (default: the first one) at --fps; "
                     "without --sequence, frames 0 .. end x fps")
          ->expected(0, 1);
  app.add_option("--fps", f.fps, "Frames per second of --animation time (default 30)");
  app.add_option("--frame-range", f.frameRange, "Render only frames A..B (inclusive) of the sequence");
  app.add_option("--view-range", f.viewRange,
                 "Write only views A..B (inclusive) of the rail, under their full-rail index; "
                 "needs --views-out");
  app.add_flag("--resume", f.resume, "Skip frames whose every output already exists and is whole");
}

Range sequenceFrames(const std::optional<CameraPath>& path, const Animation* animation, double fps) {
  if (path) return {path->first(), path->last()};
  if (!animation) throw Error("a sequence needs --sequence or --animation");
  if (!(fps > 0) || !std::isfinite(fps) || fps > 10000)
    throw Error("--fps: must be in (0, 10000], got " + std::to_string(fps));
  const double last = std::floor(animation->end * fps + 1e-9);
  if (last > 9999999) throw Error("--animation: " + std::to_string(last) + " frames are too many");
  return {0, std::max(0, static_cast<int>(last))};
}

std::string frameTag(int frame) {
  char tag[16];
  std::snprintf(tag, sizeof tag, "%04d", frame);
  return tag;
}

fs::path numberedQuiltPath(const fs::path& quilt, int frame, const QuiltLayout& layout) {
  static const std::regex kSuffix("_qs[0-9]+x[0-9]+a");
  const std::string stem = quilt.stem().string();
  std::smatch m;
  std::string numbered;
  if (std::regex_search(stem, m, kSuffix))
    numbered = stem.substr(0, m.position(0)) + "_" + frameTag(frame) + stem.substr(m.position(0));
  else
    numbered = stem + "_" + frameTag(frame) + layout.suffix();
  return quilt.parent_path() / (numbered + quilt.extension().string());
}

fs::path viewPath(const fs::path& dir, std::optional<int> frame, int view, const std::string& extension) {
  char name[32];
  std::snprintf(name, sizeof name, "view_%03d", view);
  return (frame ? dir / frameTag(*frame) : dir) / (name + extension);
}

bool outputComplete(const fs::path& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec || size < 12) return false;
  std::ifstream in(path, std::ios::binary);
  unsigned char head[8] = {}, tail[12] = {};
  in.read(reinterpret_cast<char*>(head), 8);
  in.seekg(static_cast<std::streamoff>(size - 12));
  in.read(reinterpret_cast<char*>(tail), 12);
  if (!in) return false;
  static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  if (std::memcmp(head, kPng, 8) == 0) return std::memcmp(tail, kIend, 12) == 0;
  static const unsigned char kExr[4] = {0x76, 0x2f, 0x31, 0x01};
  return std::memcmp(head, kExr, 4) == 0;
}

FrameProgress::FrameProgress(int total, bool enabled)
    : total_(total), enabled_(enabled), tty_(isatty(STDERR_FILENO)), start_(now()), lastStep_(start_) {}

double FrameProgress::framesPerSecond() const {
  return renderSeconds_ > 0 ? rendered_ / renderSeconds_ : 0.0;
}

void FrameProgress::step(int frame, bool rendered) {
  const double t = now();
  ++done_;
  if (rendered) {
    ++rendered_;
    renderSeconds_ += t - lastStep_;
  }
  lastStep_ = t;
  if (!enabled_) return;
  // Off a terminal (a batch job's log) one line every 5 s and the last, not a line per frame.
  const bool last = done_ == total_;
  if (!tty_ && !last && t - lastPrint_ < 5.0) return;
  lastPrint_ = t;
  const double fps = framesPerSecond();
  const int left = total_ - done_;
  char eta[32] = "--";
  if (fps > 0) {
    const long s = std::lround(left / fps);
    std::snprintf(eta, sizeof eta, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  }
  const int width = 30;
  const int filled = total_ ? done_ * width / total_ : width;
  std::fprintf(stderr, "%sframe %s [%s%s] %d/%d  %.2f frames/s  ETA %s%s", tty_ ? "\r" : "",
               frameTag(frame).c_str(), std::string(filled, '#').c_str(),
               std::string(width - filled, '.').c_str(), done_, total_, fps, eta,
               tty_ && !last ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace epivol::seq
