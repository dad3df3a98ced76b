// Sequences without GL: glTF node animations and their posing, camera paths, ranges, numbered
// output names, the --resume completeness check, farm range splits and assembly checks.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <glm/gtc/matrix_transform.hpp>

#include "Assemble.h"
#include "Farm.h"
#include "Sequence.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Scene.h"
#include "support/AnimatedGltf.h"

namespace epivol {
namespace {

namespace fs = std::filesystem;

SceneData animatedScene() {
  const std::string text = test::animatedGltf();
  return loadGltfFromMemory({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}, "anim.gltf");
}

// Where the quad's local point p lands at time t under the scene's first animation.
glm::dvec3 placed(const SceneData& s, double t, glm::dvec3 p) {
  const auto worlds = poseInstances(s, s.animations.at(0), t);
  return glm::dvec3(worlds.at(0) * glm::dvec4(p, 1.0));
}

void expectNear(glm::dvec3 a, glm::dvec3 b, double tol = 1e-6) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

TEST(Animation, LoaderKeepsChannelsAndNodes) {
  const SceneData s = animatedScene();
  ASSERT_EQ(s.animations.size(), 1u);
  EXPECT_EQ(s.animations[0].name, "move");
  EXPECT_EQ(s.animations[0].channels.size(), 3u);
  EXPECT_DOUBLE_EQ(s.animations[0].start, 0.0);
  EXPECT_DOUBLE_EQ(s.animations[0].end, 1.0);
  ASSERT_EQ(s.nodes.size(), 2u);
  EXPECT_EQ(s.nodes[1].parent, 0);
  ASSERT_EQ(s.nodes[1].instances.size(), 1u);
}

TEST(Animation, TranslationLerpsRotationSlerpsScaleSteps) {
  const SceneData s = animatedScene();
  // t = 0: rest. Point (0.5, 0, 0) stays.
  expectNear(placed(s, 0.0, {0.5, 0, 0}), {0.5, 0, 0});
  // t = 0.25: translation 0.5; rotation 22.5 degrees (slerp, not a normalized lerp of the
  // matrix); scale still 1 (STEP holds until 0.5).
  const double a = glm::radians(22.5);
  expectNear(placed(s, 0.25, {1, 0, 0}), {0.5 + std::cos(a), std::sin(a), 0});
  // t = 0.5: scale steps to 2; rotation 45 degrees.
  const double b = glm::radians(45.0);
  expectNear(placed(s, 0.5, {1, 0, 0}), {1.0 + 2 * std::cos(b), 2 * std::sin(b), 0});
  // Just before 0.5 the scale is still 1.
  const double c = glm::radians(90.0 * 0.4999);
  expectNear(placed(s, 0.4999, {1, 0, 0}), {2 * 0.4999 + std::cos(c), std::sin(c), 0});
  // Past the end the last key holds: translation 2, 90 degrees, scale 2.
  expectNear(placed(s, 7.0, {1, 0, 0}), {2, 2, 0});
  expectNear(placed(s, -1.0, {1, 0, 0}), {1, 0, 0});
}

TEST(Animation, RestPoseMatchesLoadedInstances) {
  const SceneData s = animatedScene();
  // Without channels, posing gives back the loaded world transforms exactly.
  Animation none;
  const auto worlds = poseInstances(s, none, 0.3);
  ASSERT_EQ(worlds.size(), s.instances.size());
  for (std::size_t i = 0; i < worlds.size(); ++i) EXPECT_EQ(worlds[i], s.instances[i].world);
}

TEST(Animation, FindByNameListsTheNames) {
  const SceneData s = animatedScene();
  EXPECT_EQ(&findAnimation(s, ""), &s.animations[0]);
  EXPECT_EQ(&findAnimation(s, "move"), &s.animations[0]);
  try {
    findAnimation(s, "walk");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'move'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(findAnimation(builtinScene("cube"), ""), Error);
}

TEST(Animation, BadSamplersAreRefused) {
  nlohmann::json doc = nlohmann::json::parse(test::animatedGltf());
  doc["animations"][0]["samplers"][0]["interpolation"] = "BOUNCY";
  std::string t = doc.dump();
  EXPECT_THROW(loadGltfFromMemory({reinterpret_cast<const std::uint8_t*>(t.data()), t.size()}, "x.gltf"), Error);
  doc = nlohmann::json::parse(test::animatedGltf());
  doc["animations"][0]["samplers"][1]["output"] = 2;  // rotation from a VEC3 accessor: wrong type
  t = doc.dump();
  EXPECT_THROW(loadGltfFromMemory({reinterpret_cast<const std::uint8_t*>(t.data()), t.size()}, "x.gltf"), Error);
  doc = nlohmann::json::parse(test::animatedGltf());
  doc["animations"][0]["channels"][0]["target"]["node"] = 9;
  t = doc.dump();
  EXPECT_THROW(loadGltfFromMemory({reinterpret_cast<const std::uint8_t*>(t.data()), t.size()}, "x.gltf"), Error);
}

TEST(CameraPath, ParsesAndInterpolates) {
  const auto path = seq::parseCameraPath(R"({"keyframes": [
      {"frame": 0, "camera": [0, 0, 10], "target": [0, 0, 0], "focus": 10},
      {"frame": 10, "camera": [10, 0, 10], "target": [0, 0, 0], "baseline": 2},
      {"frame": 20, "camera": [10, 5, 10], "target": [0, 1, 0], "focus": 20}]})", "p.json");
  EXPECT_EQ(path.first(), 0);
  EXPECT_EQ(path.last(), 20);
  const auto p5 = seq::poseAt(path, 5);
  expectNear(p5.camera, {5, 0, 10});
  ASSERT_TRUE(p5.focus && p5.baseline);
  EXPECT_DOUBLE_EQ(*p5.focus, 12.5);    // between keyframes 0 and 20, which give focus
  EXPECT_DOUBLE_EQ(*p5.baseline, 2.0);  // only keyframe 10 gives one: held
  const auto p15 = seq::poseAt(path, 15);
  expectNear(p15.camera, {10, 2.5, 10});
  expectNear(p15.target, {0, 0.5, 0});
  expectNear(seq::poseAt(path, 20).camera, {10, 5, 10});
  const auto none = seq::poseAt(seq::parseCameraPath(R"({"keyframes": [{"frame": 3, "camera": [1,2,3], "target": [0,0,0]}]})", "q"), 3);
  EXPECT_FALSE(none.focus);
  EXPECT_FALSE(none.baseline);
}

TEST(CameraPath, BadInputNamesTheProblem) {
  auto message = [](const std::string& text) {
    try {
      seq::parseCameraPath(text, "path.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(message(R"({"keyframes": []})").find("empty"), std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 0, "target": [0,0,0]}]})").find("\"camera\""), std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 1, "camera": [0,0,1], "target": [0,0,0]},
                                      {"frame": 1, "camera": [0,0,2], "target": [0,0,0]}]})").find("must increase"),
            std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 0, "camera": [0,0], "target": [0,0,0]}]})").find("3 numbers"), std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 0, "camera": [0,0,1], "target": [0,0,0], "fov": 3}]})").find("unknown field"),
            std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 0, "camera": [0,0,1], "target": [0,0,1]}]})").find("same point"), std::string::npos);
  EXPECT_NE(message(R"({"keyframes": [{"frame": 0, "camera": [0,0,1], "target": [0,0,0], "focus": -1}]})").find("positive"),
            std::string::npos);
}

TEST(Ranges, ParseAndSplit) {
  const auto r = seq::parseRange("--frame-range", "3:7");
  EXPECT_EQ(r.first, 3);
  EXPECT_EQ(r.count(), 5);
  EXPECT_EQ(seq::parseRange("--view-range", "4").count(), 1);
  for (const char* bad : {"7:3", "-1:2", "a:b", "1:", ":2", "1:2:3", ""}) {
    try {
      seq::parseRange("--view-range", bad);
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--view-range"), std::string::npos);
    }
  }
  const auto chunks = farm::splitRange(0, 9, 4);
  ASSERT_EQ(chunks.size(), 4u);
  EXPECT_EQ(chunks[0], std::make_pair(0, 2));
  EXPECT_EQ(chunks[1], std::make_pair(3, 5));
  EXPECT_EQ(chunks[2], std::make_pair(6, 7));
  EXPECT_EQ(chunks[3], std::make_pair(8, 9));
  EXPECT_EQ(farm::splitRange(5, 6, 4).size(), 2u);  // never an empty task
}

TEST(SequenceFrames, FromPathOrAnimation) {
  const SceneData s = animatedScene();
  const auto r = seq::sequenceFrames(std::nullopt, &s.animations[0], 24);
  EXPECT_EQ(r.first, 0);
  EXPECT_EQ(r.last, 24);  // 1 s at 24 fps: frames 0..24, the last on the final key
  EXPECT_THROW(seq::sequenceFrames(std::nullopt, nullptr, 24), Error);
  EXPECT_THROW(seq::sequenceFrames(std::nullopt, &s.animations[0], 0), Error);
}

TEST(Outputs, NumberedNames) {
  const QuiltLayout l = makeQuiltLayout(48, 420, 560, {8, 6});
  EXPECT_EQ(seq::numberedQuiltPath("out/seq.png", 7, l), fs::path("out/seq_0007_qs8x6a0.75.png"));
  EXPECT_EQ(seq::numberedQuiltPath("out/seq_qs8x6a0.75.exr", 12345, l), fs::path("out/seq_12345_qs8x6a0.75.exr"));
  EXPECT_EQ(seq::viewPath("v", 3, 8), fs::path("v/0003/view_008.png"));
  EXPECT_EQ(seq::viewPath("v", std::nullopt, 8), fs::path("v/view_008.png"));
}

TEST(Outputs, CompletenessCheck) {
  const fs::path dir = fs::temp_directory_path() / ("epivol-seq-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  Image8 img;
  img.width = img.height = 4;
  img.rgba.assign(64, 200);
  const Bytes png = encodePng(img);
  writeFileAtomic(dir / "a.png", png);
  EXPECT_TRUE(seq::outputComplete(dir / "a.png"));
  writeFileAtomic(dir / "b.png", std::span<const std::uint8_t>(png.data(), png.size() - 5));
  EXPECT_FALSE(seq::outputComplete(dir / "b.png"));  // truncated
  EXPECT_FALSE(seq::outputComplete(dir / "c.png"));  // absent
  fs::remove_all(dir);
}

TEST(Assemble, MissingAndDuplicateViewsAreNamed) {
  const fs::path dir = fs::temp_directory_path() / ("epivol-asm-" + std::to_string(::getpid()));
  fs::create_directories(dir / "a");
  fs::create_directories(dir / "b");
  Image8 img;
  img.width = 4;
  img.height = 2;
  img.rgba.assign(32, 0);
  for (int v : {0, 1, 3}) {
    img.rgba.assign(32, static_cast<std::uint8_t>(10 * v));
    writeFileAtomic(seq::viewPath(dir / "a", std::nullopt, v), encodePng(img));
  }
  const auto files = assemble::findViews({(dir / "a").string()});
  EXPECT_EQ(files.size(), 3u);
  try {
    assemble::checkComplete(files, 4);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing: 2"), std::string::npos) << e.what();
  }
  writeFileAtomic(seq::viewPath(dir / "b", std::nullopt, 3), encodePng(img));
  try {
    assemble::findViews({(dir / "a").string(), (dir / "b").string()});
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("view 3"), std::string::npos) << e.what();
  }
  // Complete: 0..3 over two folders, assembled into a 2x2 quilt with view 0 bottom-left.
  fs::remove(seq::viewPath(dir / "b", std::nullopt, 3));
  img.rgba.assign(32, 20);
  writeFileAtomic(seq::viewPath(dir / "b", std::nullopt, 2), encodePng(img));
  assemble::Args args;
  args.dirs = {(dir / "a").string(), (dir / "b").string()};
  args.quilt = (dir / "q.png").string();
  args.quiltGrid = "2x2";
  args.quiet = true;
  const fs::path out = assemble::run(args);
  const Image8 q = decodePng(readFile(out));
  ASSERT_EQ(q.width, 8);
  ASSERT_EQ(q.height, 4);
  EXPECT_EQ(q.pixel(0, 3)[0], 0);   // view 0: bottom-left
  EXPECT_EQ(q.pixel(4, 3)[0], 10);  // view 1: bottom-right
  EXPECT_EQ(q.pixel(0, 0)[0], 20);  // view 2: top-left
  EXPECT_EQ(q.pixel(4, 0)[0], 30);  // view 3: top-right
  fs::remove_all(dir);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(FarmSlurm, WritesTheArrayTheCollectJobAndTheSbatchLines) {
  const fs::path dir = fs::temp_directory_path() / ("epivol-farm-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "path.json") << R"({"keyframes": [{"frame": 0, "camera": [0,0,5], "target": [0,0,0]},
                                                        {"frame": 9, "camera": [1,0,5], "target": [0,0,0]}]})";
  farm::SlurmArgs a;
  a.out = (dir / "job").string();
  a.tasks = 4;
  a.split = "views";
  a.gpus = 1;
  a.epivol = "/opt/epivol";
  a.renderArgs = {"--views", "8", "--size", "64x48", "--sequence", (dir / "path.json").string(),
                  "--quilt", (dir / "out/q.png").string()};
  const auto lines = farm::writeSlurmJob(a);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[1].find("--dependency=afterok:"), std::string::npos);
  const std::string render = slurp(dir / "job/render.sbatch");
  EXPECT_NE(render.find("#SBATCH --array=0-3"), std::string::npos) << render;
  EXPECT_NE(render.find("#SBATCH --gres=gpu:1"), std::string::npos);
  EXPECT_NE(render.find("#SBATCH --requeue"), std::string::npos);
  EXPECT_NE(render.find("ranges=( 0:1 2:3 4:5 6:7 )"), std::string::npos) << render;
  EXPECT_NE(render.find("--view-range \"$range\" --resume"), std::string::npos);
  EXPECT_EQ(render.find("'--quilt'"), std::string::npos);  // the tasks write views; assemble writes the quilt
  const std::string collect = slurp(dir / "job/assemble.sbatch");
  EXPECT_EQ(collect.find("--gres"), std::string::npos);  // collecting needs no GPU
  EXPECT_NE(collect.find("$(seq 0 9)"), std::string::npos) << collect;
  EXPECT_NE(collect.find("assemble"), std::string::npos);

  // A frame split of the same sequence: 10 frames over 4 tasks, every output listed.
  a.split = "frames";
  a.gpus = 0;
  farm::writeSlurmJob(a);
  const std::string render2 = slurp(dir / "job/render.sbatch");
  EXPECT_NE(render2.find("ranges=( 0:2 3:5 6:7 8:9 )"), std::string::npos) << render2;
  EXPECT_EQ(render2.find("--gres"), std::string::npos);
  const std::string expected = slurp(dir / "job/expected.txt");
  EXPECT_EQ(std::count(expected.begin(), expected.end(), '\n'), 10);
  EXPECT_NE(expected.find("q_0009_qs4x2a1.3333.png"), std::string::npos) << expected;

  auto refused = [&](std::vector<std::string> args, const std::string& split, const std::string& why) {
    farm::SlurmArgs b = a;
    b.renderArgs = std::move(args);
    b.split = split;
    try {
      farm::writeSlurmJob(b);
      ADD_FAILURE() << why;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  refused({"--views", "8"}, "frames", "need --quilt FILE or --views-out DIR");
  refused({"--quilt", "q.png"}, "frames", "--split frames needs a sequence");
  refused({"--quilt", "q.png", "--resume"}, "views", "leave --resume out");
  refused({"--quilt", "q.exr"}, "views", "must be .png");
  refused({"--quilt", "q.png", "--views", "many"}, "views", "--views: 'many' is not an integer");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace epivol
