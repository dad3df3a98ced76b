#include "epivol/Quilt.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/QuiltMetadata.h"

using epivol::Error;
using epivol::ImageF;
using epivol::QuiltGrid;
using epivol::QuiltLayout;

namespace {

std::string errorOf(auto&& call) {
  try {
    call();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(QuiltLayoutTest, IndexMapping8x6) {
  const QuiltLayout q = epivol::makeQuiltLayout(48, 30, 40, {8, 6});
  EXPECT_EQ(q.width, 240);
  EXPECT_EQ(q.height, 240);
  EXPECT_DOUBLE_EQ(q.aspect, 0.75);
  // View 0 (leftmost camera) is the bottom-left tile: the last tile row in the top-down file.
  EXPECT_EQ(q.tileX(0), 0);
  EXPECT_EQ(q.tileY(0), 200);
  EXPECT_EQ(q.tileX(7), 210);  // end of the bottom row
  EXPECT_EQ(q.tileY(7), 200);
  EXPECT_EQ(q.tileX(8), 0);  // second row from the bottom
  EXPECT_EQ(q.tileY(8), 160);
  EXPECT_EQ(q.tileX(19), 90);  // column 3, row 2
  EXPECT_EQ(q.tileY(19), 120);
  EXPECT_EQ(q.tileX(40), 0);  // (rows - 1) * cols: the first tile in memory
  EXPECT_EQ(q.tileY(40), 0);
  EXPECT_EQ(q.tileX(47), 210);  // last view: top-right
  EXPECT_EQ(q.tileY(47), 0);
}

TEST(QuiltLayoutTest, IndexMapping5x9) {
  const QuiltLayout q = epivol::makeQuiltLayout(45, 20, 36, {5, 9});
  EXPECT_EQ(q.width, 100);
  EXPECT_EQ(q.height, 324);
  EXPECT_EQ(q.tileX(0), 0);
  EXPECT_EQ(q.tileY(0), 288);
  EXPECT_EQ(q.tileX(4), 80);
  EXPECT_EQ(q.tileY(4), 288);
  EXPECT_EQ(q.tileX(5), 0);
  EXPECT_EQ(q.tileY(5), 252);
  EXPECT_EQ(q.tileX(22), 40);  // column 2, row 4 (the middle tile)
  EXPECT_EQ(q.tileY(22), 144);
  EXPECT_EQ(q.tileX(40), 0);
  EXPECT_EQ(q.tileY(40), 0);
  EXPECT_EQ(q.tileX(44), 80);
  EXPECT_EQ(q.tileY(44), 0);
}

TEST(QuiltLayoutTest, SuffixFormatsAspect) {
  EXPECT_EQ(epivol::makeQuiltLayout(48, 420, 560, {8, 6}).suffix(), "_qs8x6a0.75");
  EXPECT_EQ(epivol::makeQuiltLayout(49, 300, 300, {7, 7}).suffix(), "_qs7x7a1");
  EXPECT_EQ(epivol::makeQuiltLayout(45, 9 * 40, 16 * 40, {5, 9}).suffix(), "_qs5x9a0.5625");
  EXPECT_EQ(epivol::makeQuiltLayout(66, 200, 300, {11, 6}).suffix(), "_qs11x6a0.6667");
  EXPECT_EQ(epivol::makeQuiltLayout(72, 1600, 900, {8, 9}).suffix(), "_qs8x9a1.7778");
  EXPECT_EQ(epivol::makeQuiltLayout(2, 30, 20, {2, 1}).suffix(), "_qs2x1a1.5");
  EXPECT_EQ(epivol::makeQuiltLayout(2, 20, 1, {2, 1}).suffix(), "_qs2x1a20");
  // 0.00005 rounds up to the fourth decimal; smaller aspects would print as "0".
  EXPECT_EQ(epivol::makeQuiltLayout(1, 1, 10000, {1, 1}).suffix(), "_qs1x1a0.0001");
  EXPECT_THROW(QuiltLayout{}.suffix(), Error) << "a hand-built layout without an aspect";
}

TEST(QuiltLayoutTest, WithQuiltSuffix) {
  const QuiltLayout q = epivol::makeQuiltLayout(48, 420, 560, {8, 6});
  using std::filesystem::path;
  EXPECT_EQ(epivol::withQuiltSuffix("out/atrium.png", q), path("out/atrium_qs8x6a0.75.png"));
  EXPECT_EQ(epivol::withQuiltSuffix("atrium.EXR", q), path("atrium_qs8x6a0.75.EXR"));
  EXPECT_EQ(epivol::withQuiltSuffix("atrium", q), path("atrium_qs8x6a0.75"));
  EXPECT_EQ(epivol::withQuiltSuffix("v1.2/atrium", q), path("v1.2/atrium_qs8x6a0.75"))
      << "a dot in a folder name is not an extension";
  // Idempotent: a second call finds the suffix and keeps the name.
  const path once = epivol::withQuiltSuffix("out/atrium.png", q);
  EXPECT_EQ(epivol::withQuiltSuffix(once, q), once);
  // An existing suffix is kept even when it describes another grid: the caller chose the name.
  EXPECT_EQ(epivol::withQuiltSuffix("atrium_qs5x9a0.5625.png", q), path("atrium_qs5x9a0.5625.png"));
  // Only "_qs<digits>x<digits>a" counts, and only in the file name.
  EXPECT_EQ(epivol::withQuiltSuffix("my_qsdata.png", q), path("my_qsdata_qs8x6a0.75.png"));
  EXPECT_EQ(epivol::withQuiltSuffix("a_qs8x6.png", q), path("a_qs8x6_qs8x6a0.75.png"));
  EXPECT_EQ(epivol::withQuiltSuffix("r_qs8x6a0.75/atrium.png", q),
            path("r_qs8x6a0.75/atrium_qs8x6a0.75.png"));
  EXPECT_THROW(epivol::withQuiltSuffix("out/", q), Error);
}

TEST(QuiltLayoutTest, DefaultGrids) {
  auto grid = [](int views) {
    const QuiltGrid g = epivol::defaultQuiltGrid(views);
    return std::to_string(g.cols) + "x" + std::to_string(g.rows);
  };
  // Looking Glass presets.
  EXPECT_EQ(grid(48), "8x6");
  EXPECT_EQ(grid(45), "5x9");
  EXPECT_EQ(grid(72), "8x9");
  EXPECT_EQ(grid(66), "11x6");
  EXPECT_EQ(grid(49), "7x7");
  EXPECT_EQ(grid(1), "1x1");
  // The fallback rule: rows <= cols <= 2 rows, fewest empty tiles, then most square.
  EXPECT_EQ(grid(12), "4x3");
  EXPECT_EQ(grid(10), "4x3");  // 5x2 would be full but is a strip
  EXPECT_EQ(grid(9), "3x3");
  EXPECT_EQ(grid(100), "10x10");
  EXPECT_EQ(grid(32), "8x4");
  EXPECT_EQ(grid(47), "8x6");  // a prime still gets a near-square grid
  EXPECT_EQ(grid(7), "4x2");
  EXPECT_EQ(grid(3), "2x2");
  EXPECT_EQ(grid(2), "2x1");
  EXPECT_NE(errorOf([] { epivol::defaultQuiltGrid(0); }).find("0"), std::string::npos);
}

TEST(QuiltLayoutTest, MakeLayoutRejectsBadValues) {
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(0, 10, 10, {1, 1});
            }).find("got 0"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(4, -3, 10, {2, 2});
            }).find("got -3"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(4, 10, 0, {2, 2});
            }).find("height"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(4, 10, 10, {0, 2});
            }).find("columns"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(49, 10, 10, {8, 6});
            }).find("8x6 grid cannot hold 49 views"),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              epivol::makeQuiltLayout(4, 1 << 30, 10, {2, 2});
            }).find("too large"),
            std::string::npos);
}

TEST(QuiltAssembleTest, PlacesEachViewAtItsTile) {
  // 45 views in an 8x6 grid leave the last 3 tiles (top row, right) unused.
  const int views = 45, tw = 3, th = 2;
  const QuiltLayout q = epivol::makeQuiltLayout(views, tw, th, {8, 6});
  std::vector<ImageF> images;
  for (int i = 0; i < views; ++i) {
    ImageF v{tw, th, {}, {}};
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        // Colour encodes view and pixel, so a flipped or shifted tile is caught too.
        v.rgba.insert(v.rgba.end(), {float(i), float(x), float(y), 1.0f});
        v.depth.push_back(float(100 * i + 10 * y + x));
      }
    images.push_back(v);
  }
  const ImageF quilt = epivol::assembleQuilt(images, q);
  ASSERT_EQ(quilt.width, 24);
  ASSERT_EQ(quilt.height, 12);
  ASSERT_TRUE(quilt.hasDepth());

  // The first pixel in memory is view 40's top-left pixel; view 0 sits at the bottom-left.
  EXPECT_EQ(quilt.pixel(0, 0)[0], 40.0f);
  EXPECT_EQ(quilt.pixel(0, 10)[0], 0.0f);
  EXPECT_EQ(quilt.pixel(23, 11)[0], 7.0f);  // bottom-right: the end of the first row of views
  EXPECT_EQ(quilt.pixel(23, 0)[3], 0.0f);   // top-right: unused, transparent
  for (int i = 0; i < views; ++i) {
    const int col = i % 8, rowFromBottom = i / 8;
    const int x0 = col * tw, y0 = (5 - rowFromBottom) * th;
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const float* p = quilt.pixel(x0 + x, y0 + y);
        EXPECT_EQ(p[0], float(i)) << "view " << i;
        EXPECT_EQ(p[1], float(x));
        EXPECT_EQ(p[2], float(y));
        EXPECT_EQ(p[3], 1.0f);
        EXPECT_EQ(quilt.depth[static_cast<size_t>(y0 + y) * quilt.width + x0 + x],
                  float(100 * i + 10 * y + x));
      }
  }
  for (int tile = views; tile < 48; ++tile)
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const int qx = q.tileX(tile) + x, qy = q.tileY(tile) + y;
        ASSERT_EQ(qy, y) << "unused tiles are in the top row";
        const float* p = quilt.pixel(qx, qy);
        EXPECT_EQ(p[0] + p[1] + p[2] + p[3], 0.0f) << "unused tile " << tile << " not transparent";
        EXPECT_EQ(quilt.depth[static_cast<size_t>(qy) * quilt.width + qx],
                  std::numeric_limits<float>::infinity());
      }

  // One view without depth drops the depth plane rather than inventing values.
  images[3].depth.clear();
  EXPECT_FALSE(epivol::assembleQuilt(images, q).hasDepth());
}

TEST(QuiltAssembleTest, RejectsMismatchedViews) {
  const QuiltLayout q = epivol::makeQuiltLayout(4, 2, 2, {2, 2});
  const ImageF ok{2, 2, std::vector<float>(16, 0.5f), {}};
  EXPECT_NO_THROW(epivol::assembleQuilt({ok, ok, ok, ok}, q));
  EXPECT_THROW(epivol::assembleQuilt({ok, ok, ok}, q), Error);
  const ImageF wide{3, 2, std::vector<float>(24, 0.5f), {}};
  EXPECT_NE(errorOf([&] {
              epivol::assembleQuilt({ok, ok, wide, ok}, q);
            }).find("view 2 is 3x2"),
            std::string::npos);
  QuiltLayout padded = q;
  padded.height += 1;
  EXPECT_THROW(epivol::assembleQuilt({ok, ok, ok, ok}, padded), Error);
}

// ---- Quilt metadata: the name's suffix, the sidecar, the EXR attributes ----------------------

TEST(QuiltMetadata, SuffixParsesBackTheLayout) {
  using epivol::parseQuiltSuffix;
  const QuiltLayout layout = epivol::makeQuiltLayout(45, 819, 455, {5, 9});
  const auto q = parseQuiltSuffix(epivol::withQuiltSuffix("out/lkg.exr", layout));
  ASSERT_TRUE(q);
  EXPECT_EQ(q->viewX, 5);
  EXPECT_EQ(q->viewY, 9);
  EXPECT_EQ(q->viewTotal, 45);
  EXPECT_NEAR(q->aspect, 819.0 / 455.0, 1e-4);
  // A numbered sequence frame, and the last suffix when a stem has two.
  EXPECT_EQ(parseQuiltSuffix("seq_0012_qs8x6a0.75.png")->viewX, 8);
  EXPECT_EQ(parseQuiltSuffix("a_qs2x2a1_qs11x6a0.5625.png")->viewX, 11);
  EXPECT_DOUBLE_EQ(parseQuiltSuffix("x_qs11x6a0.5625.exr")->aspect, 0.5625);
  for (const char* none : {"atrium.png", "q_qs8x6.png", "q_qsAx6a1.png", "q_qs0x6a1.png"})
    EXPECT_FALSE(parseQuiltSuffix(none)) << none;
  EXPECT_EQ(epivol::quiltSidecarPath("out/a_qs8x6a0.75.png"), "out/a_qs8x6a0.75.json");
}

TEST(QuiltMetadata, SidecarRoundTripsAndNamesBadFields) {
  epivol::QuiltMetadata q{11, 6, 64, 0.5625, true, 0.25, 1.5};
  const std::string json = epivol::quiltSidecarJson(q);
  EXPECT_NE(json.find("\"quilt_settings\""), std::string::npos);
  EXPECT_EQ(epivol::parseQuiltSidecar(json, "s.json"), q);
  // The playlist's other spelling of invertViews, and focus/zoom left out.
  const auto other = epivol::parseQuiltSidecar(
      R"({"quilt_settings": {"viewX": 8, "viewY": 6, "viewTotal": 48, "aspect": 0.75, "invertViews": 1}})",
      "s.json");
  EXPECT_TRUE(other.invertViews);
  EXPECT_EQ(other.focus, 0);
  EXPECT_EQ(other.zoom, 1);
  const std::pair<const char*, const char*> bad[] = {
      {"[]", "not a JSON object"},
      {R"({"focus": 0})", "no quilt_settings"},
      {R"({"quilt_settings": {"viewX": 0, "viewY": 6, "viewTotal": 1, "aspect": 1}})", "viewX"},
      {R"({"quilt_settings": {"viewX": 2, "viewY": 2, "viewTotal": 5, "aspect": 1}})", "viewTotal 5 exceeds"},
      {R"({"quilt_settings": {"viewX": 2, "viewY": 2, "viewTotal": 4, "aspect": "wide"}})", "aspect"},
      {R"({"quilt_settings": {"viewX": 2, "viewY": 2, "viewTotal": 4, "aspect": 1}, "zoom": "x"})", "zoom"},
  };
  for (const auto& [text, needle] : bad) {
    const std::string message = errorOf([&] { epivol::parseQuiltSidecar(text, "s.json"); });
    EXPECT_NE(message.find("s.json"), std::string::npos) << text;
    EXPECT_NE(message.find(needle), std::string::npos) << text << ": " << message;
  }
}

TEST(QuiltMetadata, ExrAttributesRoundTrip) {
  ImageF image;
  image.width = 6;
  image.height = 4;
  image.rgba.assign(6 * 4 * 4, 0.5f);
  const epivol::QuiltMetadata q{3, 2, 5, 16.0 / 9.0, false, -0.5, 2};
  const auto with = epivol::readExrQuiltMetadata(epivol::encodeExr(image, false, q));
  ASSERT_TRUE(with);
  EXPECT_EQ(*with, q);
  EXPECT_FALSE(epivol::readExrQuiltMetadata(epivol::encodeExr(image, false)));
  EXPECT_THROW(epivol::readExrQuiltMetadata(std::vector<std::uint8_t>{1, 2, 3}), Error);
}
