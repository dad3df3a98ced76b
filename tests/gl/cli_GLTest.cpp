// The offline CLI as a user runs it: the default command, quilt files, bad arguments.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "epivol/ImageIO.h"
#include "epivol/QuiltMetadata.h"
#include "epivol/protocol/Devices.h"
#include "support/RunCli.h"

namespace fs = std::filesystem;

namespace {

using epivol::test::Result;
using epivol::test::run;

fs::path tempDir(const std::string& name) { return epivol::test::tempDir("cli", name); }

// `epivol render` with no arguments: builtin:atrium, 48 views of 420x560 into an 8x6 quilt
// (3360 x 3360) named with the Looking Glass suffix, and a timing line.
TEST(Cli, DefaultRenderWritesNonBlankQuilt) {
  const fs::path dir = tempDir("default");
  const Result r = run("render", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("ms per frame"), std::string::npos) << r.output;
  const fs::path quilt = dir / "out" / "atrium_qs8x6a0.75.png";  // outputs go under out/
  ASSERT_TRUE(fs::exists(quilt)) << r.output;
  EXPECT_TRUE(fs::exists(dir / "out" / "atrium_qs8x6a0.75.json")) << "no sidecar";
  const epivol::Image8 img = epivol::decodePng(epivol::readFile(quilt));
  EXPECT_EQ(img.width, 3360);
  EXPECT_EQ(img.height, 3360);
  // Non-blank in every tile: each view's centre pixel is covered and not black.
  for (int v = 0; v < 48; ++v) {
    const int x = (v % 8) * 420 + 210, y = (5 - v / 8) * 560 + 280;
    const auto* px = img.pixel(x, y);
    EXPECT_EQ(px[3], 255) << "view " << v;
    EXPECT_GT(px[0] + px[1] + px[2], 30) << "view " << v;
  }
  fs::remove_all(dir);
}

TEST(Cli, ExrQuiltWithDepthAndReport) {
  const fs::path dir = tempDir("exr");
  const Result r = run("render --scene builtin:cube --views 5 --size 40x30 --pipeline deferred "
                       "--quilt q.exr --depth --report r.json --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  const fs::path quilt = dir / "q_qs3x2a1.3333.exr";
  ASSERT_TRUE(fs::exists(quilt)) << r.output;
  const epivol::ImageF img = epivol::decodeExr(epivol::readFile(quilt));
  EXPECT_EQ(img.width, 120);
  EXPECT_EQ(img.height, 60);
  ASSERT_TRUE(img.hasDepth());
  std::ifstream in(dir / "r.json");
  const auto report = nlohmann::json::parse(in);
  for (const char* key : {"scene", "views", "width", "height", "pipeline", "gl_renderer", "frames",
                          "frame_ms", "gpu_ms", "stages_ms", "memory_bytes"})
    EXPECT_TRUE(report.contains(key)) << key;
  EXPECT_EQ(report["views"], 5);
  EXPECT_GT(report["memory_bytes"]["total"].get<double>(), 0);
  fs::remove_all(dir);
}

TEST(Cli, ReferenceReportsQualityPerView) {
  const fs::path dir = tempDir("quality");
  const Result r = run("render --scene builtin:atrium --detail 0 --views 4 --size 64x48 "
                       "--pipeline dual --reference deferred --report r.json --views-out v "
                       "--error-maps e --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(dir / "r.json");
  const auto report = nlohmann::json::parse(in);
  ASSERT_TRUE(report.contains("quality"));
  EXPECT_EQ(report["quality"]["per_view"].size(), 4u);
  EXPECT_EQ(report["reference"]["pipeline"], "deferred");
  EXPECT_TRUE(fs::exists(dir / "v" / "view_003.png"));
  EXPECT_TRUE(fs::exists(dir / "e" / "error_003.png"));
  fs::remove_all(dir);
}

// --acquisition single-pass renders through fragment lists and says so in the report.
TEST(Cli, SinglePassAcquisitionIsReported) {
  const fs::path dir = tempDir("single_pass");
  const Result r = run("render --scene builtin:atrium --detail 0 --views 4 --size 64x48 "
                       "--pipeline dual --acquisition single-pass --report r.json --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(dir / "r.json");
  const auto report = nlohmann::json::parse(in);
  EXPECT_EQ(report["options"]["acquisition"], "single-pass");
  EXPECT_GT(report["counters"]["fragments_source1"].get<double>(), 0);
  EXPECT_EQ(report["counters"]["acquisition_fallbacks"].get<double>(), 0);
  EXPECT_GT(report["memory_bytes"]["fragment_nodes"].get<double>(), 0);
  fs::remove_all(dir);
}

// --visibility on reaches the renderer: the report's options and counters say so, and the layers
// behind the first lose pixels (the atrium's default rail).
TEST(Cli, VisibilityIsReported) {
  const fs::path dir = tempDir("visibility");
  const Result r = run("render --scene builtin:atrium --detail 0 --views 8 --size 128x96 "
                       "--pipeline dual --visibility on --report r.json --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(dir / "r.json");
  const auto report = nlohmann::json::parse(in);
  EXPECT_EQ(report["options"]["visibility"], true);
  EXPECT_EQ(report["counters"]["visibility"].get<double>(), 1);
  EXPECT_GT(report["counters"]["visibility_removed"].get<double>(), 0);
  EXPECT_GT(report["memory_bytes"]["visibility_estimation"].get<double>(), 0);
  fs::remove_all(dir);
}

// Bad arguments: a non-zero exit and a message naming the problem, never a crash.
TEST(Cli, BadArgumentsAreNamed) {
  const fs::path dir = tempDir("bad");
  const std::pair<const char*, const char*> cases[] = {
      {"render --size 0x10", "--size"},
      {"render --size abc", "--size"},
      {"render --camera 1,2", "--camera"},
      {"render --camera 1,2,nan", "--camera"},
      {"render --views 0", "--views"},
      {"render --pipeline nope", "--pipeline"},
      {"render --quilt out.jpg", "--quilt"},
      {"render --view-cone 30", "--view-cone"},
      {"render --fov 180", "fov"},
      {"render --near 5 --far 1", "far"},
      {"render --scene /nonexistent.gltf", "nonexistent"},
      {"render --scene builtin:nope", "nope"},
      {"render --ssao maybe", "--ssao"},
      {"render --acquisition kbuffer", "--acquisition"},
      {"render --fragment-budget -1", "--fragment-budget"},
      {"render --visibility maybe", "--visibility"},
      {"bench --visibility maybe --no-real-scenes --views 2 --sizes 8x8", "--visibility"},
      {"render --device hololamp", "--device"},
      {"render --max-layers 0", "--max-layers"},
      {"render --spec-mode piecewise", "--spec-mode piecewise needs --specular on"},
      {"render --specular on --spec-mode vertex", "--spec-mode"},
      {"render --specular on --spec-mode piecewise --spec-splits 0", "--spec-splits"},
      {"render --specular on --spec-mode piecewise --spec-splits 33", "--spec-splits"},
      {"render --specular on --spec-splits 8", "--spec-splits is for --spec-mode piecewise"},
      {"render --specular on --spec-mode piecewise --interpolator geometry --pipeline dual --size 8x8 --views 2",
       "needs the compute interpolator"},
      {"info --quilt missing.png", "missing.png"},
  };
  for (const auto& [args, needle] : cases) {
    const Result r = run(args, dir);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_LT(r.code, 128) << args << ": killed by a signal";
    EXPECT_NE(r.output.find(needle), std::string::npos) << args << ": " << r.output;
  }
  fs::remove_all(dir);
}

// Frames beyond the context's limits or the memory budget are refused before anything is
// allocated, with the limit named; 8 views of 4096 x 4096 (a 2 GiB float quilt, inside the
// daemon's default limits) used to crash in Mesa's memcpy. Rendering it takes about a minute
// on llvmpipe here, so the test refuses it with a small --memory-budget instead.
TEST(Cli, OversizeFramesAreRefusedNotCrashed) {
  const fs::path dir = tempDir("oversize");
  const std::pair<const char*, const char*> cases[] = {
      {"render --scene builtin:cube --pipeline multiview --views 8 --size 4096x4096 "
       "--memory-budget 1GiB",
       "--memory-budget"},
      {"render --scene builtin:cube --pipeline multiview --views 64 --size 4096x4096",
       "render memory too large"},
      {"render --scene builtin:cube --pipeline dual --views 8 --size 4096x4096",
       "GL_MAX_ARRAY_TEXTURE_LAYERS"},
      {"render --scene builtin:cube --pipeline deferred --views 2 --size 32768x2",
       "GL_MAX_TEXTURE_SIZE"},
  };
  for (const auto& [args, needle] : cases) {
    const Result r = run(args, dir);
    EXPECT_EQ(r.code, 1) << args << ": " << r.output;
    EXPECT_NE(r.output.find(needle), std::string::npos) << args << ": " << r.output;
  }
  fs::remove_all(dir);
}

TEST(Cli, BenchWritesCsvJsonAndSvg) {
  const fs::path dir = tempDir("bench");
  const Result r = run("bench --scenes builtin:cube@0 --views 2 4 --sizes 32x24 --frames 1 "
                       "--rounds 2 --no-real-scenes --out b --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"results.csv", "results.json", "report.svg"})
    EXPECT_TRUE(fs::exists(dir / "b" / f)) << f;
  std::ifstream in(dir / "b" / "results.json");
  const auto doc = nlohmann::json::parse(in);
  EXPECT_EQ(doc["results"].size(), 8u);  // 2 view counts x 4 pipelines
  for (const auto& row : doc["results"]) {
    EXPECT_EQ(row["samples"], 2);  // 1 frame x 2 rounds
    EXPECT_GT(row["f0_ms"].get<double>(), 0);
  }
  fs::remove_all(dir);
}

TEST(Cli, ListDevicesNamesEveryPreset) {
  const fs::path dir = tempDir("devices");
  const Result r = run("render --list-devices", dir);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const auto& d : epivol::protocol::devicePresets())
    EXPECT_NE(r.output.find(std::string(d.name) + " "), std::string::npos) << d.name << "\n" << r.output;
  EXPECT_NE(r.output.find("3360x3360"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

// Each preset's quilt, rendered by --device at a small tile (explicit --size overrides the
// preset's), opens with the preset's grid and aspect in every metadata reader: the name's
// suffix, the sidecar and, for EXR, the header attributes; `epivol info --quilt` agrees.
TEST(Cli, EveryDevicePresetsQuiltReadsBackItsGrid) {
  const fs::path dir = tempDir("device_quilts");
  for (const auto& d : epivol::protocol::devicePresets()) {
    SCOPED_TRACE(std::string(d.name));
    const std::string ext = d.name == std::string_view("portrait") ? ".png" : ".exr";
    const Result r = run("render --scene builtin:cube --pipeline deferred --device " +
                             std::string(d.name) + " --size 8x8 --quilt q_" + std::string(d.name) +
                             ext + " --quiet", dir);
    ASSERT_EQ(r.code, 0) << r.output;
    const epivol::QuiltLayout layout =
        epivol::makeQuiltLayout(d.views, 8, 8, {d.cols, d.rows});
    epivol::QuiltLayout named = layout;
    named.aspect = d.aspect;
    const fs::path quilt = dir / ("q_" + std::string(d.name) + named.suffix() + ext);
    ASSERT_TRUE(fs::exists(quilt)) << r.output;

    const auto fromName = epivol::parseQuiltSuffix(quilt);
    ASSERT_TRUE(fromName);
    EXPECT_EQ(fromName->viewX, d.cols);
    EXPECT_EQ(fromName->viewY, d.rows);
    EXPECT_NEAR(fromName->aspect, d.aspect, 1e-4);  // the name prints 4 decimals
    const epivol::Bytes sidecarText = epivol::readFile(epivol::quiltSidecarPath(quilt));
    const epivol::QuiltMetadata sidecar = epivol::parseQuiltSidecar(
        std::string(sidecarText.begin(), sidecarText.end()), "sidecar");
    EXPECT_EQ(sidecar.viewX, d.cols);
    EXPECT_EQ(sidecar.viewY, d.rows);
    EXPECT_EQ(sidecar.viewTotal, d.views);
    EXPECT_DOUBLE_EQ(sidecar.aspect, d.aspect);
    EXPECT_FALSE(sidecar.invertViews);
    if (ext == ".exr") {
      const auto attributes = epivol::readExrQuiltMetadata(epivol::readFile(quilt));
      ASSERT_TRUE(attributes);
      EXPECT_EQ(*attributes, sidecar);
    }
    const Result info = run("info --quilt '" + quilt.string() + "'", dir);
    EXPECT_EQ(info.code, 0) << info.output;
    const std::string grid = std::to_string(d.cols) + "x" + std::to_string(d.rows) + " tiles";
    EXPECT_NE(info.output.find("name       " + grid), std::string::npos) << info.output;
    EXPECT_NE(info.output.find(": " + grid + ", " + std::to_string(d.views) + " views"),
              std::string::npos)
        << info.output;
    if (ext == ".exr") {
      EXPECT_NE(info.output.find("exr        " + grid), std::string::npos) << info.output;
    }
    EXPECT_NE(info.output.find("all sources agree"), std::string::npos) << info.output;
  }
  fs::remove_all(dir);
}

TEST(Cli, InfoQuiltNamesADisagreement) {
  const fs::path dir = tempDir("info_mismatch");
  ASSERT_EQ(run("render --scene builtin:cube --pipeline deferred --views 4 --size 8x8 "
                "--quilt q.png --quiet", dir).code, 0);
  const fs::path quilt = dir / "q_qs2x2a1.png";
  ASSERT_TRUE(fs::exists(quilt));
  EXPECT_EQ(run("info --quilt q_qs2x2a1.png", dir).code, 0);
  std::ofstream(epivol::quiltSidecarPath(quilt))
      << R"({"quilt_settings": {"viewX": 4, "viewY": 1, "viewTotal": 4, "aspect": 1}})";
  const Result r = run("info --quilt q_qs2x2a1.png", dir);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("mismatch"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

}  // namespace
