// Sequences through the offline CLI as a user runs them: numbered outputs, glTF animation,
// kill at a random frame + --resume, --view-range against a full render, `epivol assemble`
// against a single-process quilt, and the errors for bad sequence flags.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "epivol/ImageIO.h"
#include "support/RunCli.h"
#include "support/AnimatedGltf.h"

namespace fs = std::filesystem;

namespace {

using epivol::test::Result;
using epivol::test::run;

const std::string kEpivol = EPIVOL_BIN_DIR "/epivol";

fs::path tempDir(const std::string& name) { return epivol::test::tempDir("seq", name); }

void writeText(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

// Every regular file under `dir`, relative, sorted.
std::vector<std::string> listFiles(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

bool sameBytes(const fs::path& a, const fs::path& b) { return epivol::readFile(a) == epivol::readFile(b); }

// A camera path around the atrium: three keyframes, frames 0..N-1, focus on the first and last.
std::string atriumPath(int frames) {
  return R"({"keyframes": [
    {"frame": 0, "camera": [-1.5, 2.0, 6.0], "target": [0, 1.5, 0], "focus": 6},
    {"frame": )" + std::to_string(frames / 2) + R"(, "camera": [0.0, 2.5, 5.0], "target": [0, 1.5, 0]},
    {"frame": )" + std::to_string(frames - 1) + R"(, "camera": [1.5, 2.0, 6.0], "target": [0, 1.0, 0], "focus": 7}]})";
}

TEST(Sequence, NumberedQuiltsAndViewFolders) {
  const fs::path dir = tempDir("numbered");
  writeText(dir / "path.json", atriumPath(4));
  const Result r = run("render --scene builtin:atrium --detail 0 --views 8 --size 64x48 --sequence path.json "
                       "--quilt out/seq.png --views-out views --report rep.json", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("4 frames (4 rendered, 0 skipped)"), std::string::npos) << r.output;
  for (int f = 0; f < 4; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "out/seq_%04d_qs4x2a1.3333.png", f);
    EXPECT_TRUE(fs::exists(dir / name)) << name << "\n" << r.output;
    std::snprintf(name, sizeof name, "views/%04d/view_007.png", f);
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  }
  // The camera moves, so consecutive frames differ.
  EXPECT_FALSE(sameBytes(dir / "out/seq_0000_qs4x2a1.3333.png", dir / "out/seq_0003_qs4x2a1.3333.png"));
  // --frame-range renders a part, with the same bytes as the whole run's frames.
  const Result part = run("render --scene builtin:atrium --detail 0 --views 8 --size 64x48 --sequence path.json "
                          "--quilt part/seq.png --frame-range 2:3 --quiet", dir);
  ASSERT_EQ(part.code, 0) << part.output;
  EXPECT_EQ(listFiles(dir / "part").size(), 4u);  // two quilts and their sidecars
  EXPECT_TRUE(fs::exists(dir / "part/seq_0002_qs4x2a1.3333.json"));
  EXPECT_TRUE(sameBytes(dir / "part/seq_0002_qs4x2a1.3333.png", dir / "out/seq_0002_qs4x2a1.3333.png"));
  EXPECT_TRUE(sameBytes(dir / "part/seq_0003_qs4x2a1.3333.png", dir / "out/seq_0003_qs4x2a1.3333.png"));
  // Frame 0 is byte for byte a single render from keyframe 0's camera, target and focus: the
  // sequence adds nothing of its own to a frame's rail.
  const Result one = run("render --scene builtin:atrium --detail 0 --views 8 --size 64x48 --quiet "
                         "--camera -1.5,2,6 --target 0,1.5,0 --focus 6 --quilt one/q.png", dir);
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_TRUE(sameBytes(dir / "one/q_qs4x2a1.3333.png", dir / "out/seq_0000_qs4x2a1.3333.png"));
  fs::remove_all(dir);
}

TEST(Sequence, KilledAtARandomFrameThenResumedMatchesAnUninterruptedRun) {
  const fs::path dir = tempDir("resume");
  const int frames = 16;
  writeText(dir / "path.json", atriumPath(frames));
  const std::string args = "render --scene builtin:atrium --detail 0 --views 12 --size 96x72 --sequence path.json --quiet";
  const Result whole = run(args + " --quilt whole/seq.png --views-out whole/views", dir);
  ASSERT_EQ(whole.code, 0) << whole.output;

  // Kill -9 once a random number of frames are complete: no clean-up code runs.
  std::random_device rd;
  const int killAfter = std::uniform_int_distribution<int>(1, frames - 3)(rd);
  std::printf("killing after %d complete frames\n", killAfter);
  fs::create_directories(dir / "cut");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string cmd = "cd '" + dir.string() + "' && exec '" + kEpivol + "' " + args +
                            " --quilt cut/seq.png --views-out cut/views >/dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  int quilts = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    quilts = 0;
    for (const auto& e : fs::directory_iterator(dir / "cut"))
      quilts += e.path().extension() == ".png" && e.path().string().find(".tmp-") == std::string::npos;
    if (quilts >= killAfter) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before the kill; make frames slower";
  ASSERT_GE(quilts, killAfter);
  ASSERT_LT(quilts, frames);
  // Frames whose quilt and every view were written before the kill (the last quilt's views may
  // not all be there yet).
  int complete = 0;
  for (int f = 0; f < frames; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "cut/seq_%04d_qs4x3a1.3333.png", f);
    bool all = fs::exists(dir / name);
    for (int v = 0; v < 12 && all; ++v) {
      std::snprintf(name, sizeof name, "cut/views/%04d/view_%03d.png", f, v);
      all = fs::exists(dir / name);
    }
    complete += all;
  }

  const Result resumed = run(args + " --quilt cut/seq.png --views-out cut/views --resume", dir);
  ASSERT_EQ(resumed.code, 0) << resumed.output;
  // The frames written before the kill were skipped, not rendered again.
  EXPECT_NE(resumed.output.find(", " + std::to_string(complete) + " skipped"), std::string::npos)
      << "complete frames before the resume: " << complete << "\n" << resumed.output;
  // The same files (a temp file the kill left behind is removed by --resume) with the same bytes.
  const std::vector<std::string> cut = listFiles(dir / "cut"), ref = listFiles(dir / "whole");
  ASSERT_EQ(cut, ref);
  for (const auto& f : ref) EXPECT_TRUE(sameBytes(dir / "whole" / f, dir / "cut" / f)) << f;
  fs::remove_all(dir);
}

TEST(Sequence, GltfAnimationMovesTheMesh) {
  const fs::path dir = tempDir("anim");
  writeText(dir / "anim.gltf", epivol::test::animatedGltf("slide"));
  const Result r = run("render --scene anim.gltf --views 4 --size 64x48 --animation slide --fps 4 "
                       "--views-out v --pipeline deferred --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("5 frames"), std::string::npos) << r.output;  // 1 s at 4 fps: 0..4
  // Covered pixels' mean x in view 0: the parent slides +x, so it grows frame to frame.
  auto centroid = [&](int frame) {
    char name[64];
    std::snprintf(name, sizeof name, "v/%04d/view_000.png", frame);
    const epivol::Image8 img = epivol::decodePng(epivol::readFile(dir / name));
    double sx = 0, n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        if (img.pixel(x, y)[3] > 0) sx += x, n += 1;
    return n > 0 ? sx / n : -1.0;
  };
  const double c0 = centroid(0), c2 = centroid(2), c4 = centroid(4);
  ASSERT_GT(c0, 0);
  EXPECT_GT(c2, c0 + 2) << c0 << " " << c2;
  EXPECT_GT(c4, c2 + 2) << c2 << " " << c4;
  // An unknown animation name is refused with the names there are.
  const Result bad = run("render --scene anim.gltf --views 4 --size 64x48 --animation walk --views-out w", dir);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("'slide'"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

// Views A..B of a rail are the same pixels as in a full render, for a reference and an
// epipolar pipeline (whose source cameras stay those of the full rail), and assembling
// two view ranges gives the single-process quilt byte for byte.
TEST(ViewRange, MatchesFullRenderAndAssemblesToTheSameQuilt) {
  const fs::path dir = tempDir("views");
  for (const char* pipeline : {"deferred", "dual"}) {
    const std::string args = std::string("render --scene builtin:atrium --detail 0 --views 8 --size 64x48 --quiet --pipeline ") + pipeline;
    const fs::path d = dir / pipeline;
    fs::create_directories(d);
    ASSERT_EQ(run(args + " --views-out full --quilt single.png", d).code, 0);
    const Result a = run(args + " --view-range 0:2 --views-out a", d);
    ASSERT_EQ(a.code, 0) << a.output;
    const Result b = run(args + " --view-range 3:7 --views-out b", d);
    ASSERT_EQ(b.code, 0) << b.output;
    EXPECT_EQ(listFiles(d / "a").size(), 3u);
    EXPECT_EQ(listFiles(d / "b"), (std::vector<std::string>{"view_003.png", "view_004.png", "view_005.png",
                                                              "view_006.png", "view_007.png"}));
    for (int v = 3; v <= 7; ++v) {
      const std::string name = "view_00" + std::to_string(v) + ".png";
      EXPECT_TRUE(sameBytes(d / "full" / name, d / "b" / name)) << pipeline << " " << name;
    }
    const Result as = run("assemble a b --quilt joined.png", d);
    ASSERT_EQ(as.code, 0) << as.output;
    EXPECT_TRUE(sameBytes(d / "single_qs4x2a1.3333.png", d / "joined_qs4x2a1.3333.png")) << pipeline;
    // A missing view is named.
    fs::remove(d / "b/view_005.png");
    const Result missing = run("assemble a b --quilt broken.png", d);
    EXPECT_NE(missing.code, 0);
    EXPECT_NE(missing.output.find("missing: 5"), std::string::npos) << missing.output;
  }
  fs::remove_all(dir);
}

TEST(Sequence, BadFlagsAreNamed) {
  const fs::path dir = tempDir("bad");
  writeText(dir / "path.json", atriumPath(4));
  const std::string base = "render --scene builtin:cube --views 8 --size 32x24 ";
  struct Case {
    std::string args, expect;
  };
  for (const Case& c : std::vector<Case>{
           {"--frame-range 0:3", "--frame-range needs --sequence"},
           {"--resume --report r.json --quilt q.png", "cannot go with --reference or --report"},
           {"--sequence path.json --frame-range 2:9", "outside the sequence's frames 0:3"},
           {"--sequence path.json --frame-range 3:1", "B is less than A"},
           {"--sequence nothere.json", "cannot read 'nothere.json'"},
           {"--view-range 4:8 --views-out v", "goes past the last view (7)"},
           {"--view-range 0:3 --quilt q.png", "give --views-out DIR instead of --quilt"},
           {"--view-range 0:3", "--view-range needs --views-out"},
           {"--animation", "has no node animations"},
           {"--sequence path.json --frames 3", "--frames repeats one rail"},
       }) {
    const Result r = run(base + c.args, dir);
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.args << "\n" << r.output;
  }
  fs::remove_all(dir);
}

}  // namespace
