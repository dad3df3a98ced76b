#include "epivol/ImageIO.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "epivol/Error.h"

namespace fs = std::filesystem;
using epivol::Bytes;
using epivol::Error;
using epivol::Image8;
using epivol::ImageF;

namespace {

Image8 randomImage8(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  Image8 image{width, height, {}};
  image.rgba.resize(static_cast<std::size_t>(width) * height * 4);
  for (auto& v : image.rgba) v = static_cast<std::uint8_t>(byte(rng));
  return image;
}

ImageF randomImageF(int width, int height, bool withDepth, unsigned seed) {
  std::mt19937 rng(seed);
  // Colours span HDR values and tiny ones (half subnormals start below 6.1e-5).
  std::uniform_real_distribution<float> exponent(-8.0f, 8.0f);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  ImageF image{width, height, {}, {}};
  image.rgba.resize(static_cast<std::size_t>(width) * height * 4);
  for (std::size_t i = 0; i < image.rgba.size(); ++i)
    image.rgba[i] = i % 4 == 3 ? unit(rng) : std::exp2(exponent(rng));
  if (withDepth) {
    image.depth.resize(static_cast<std::size_t>(width) * height);
    for (auto& d : image.depth) d = 0.1f + 1000.0f * unit(rng);
    image.depth[0] = std::numeric_limits<float>::infinity();  // background
  }
  return image;
}

// A scratch folder per test, removed afterwards.
class ImageFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("epivol_" + std::string(info->test_suite_name()) + "_" +
                                        info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::vector<std::string> entries() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename());
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

// Hand-assembled uncompressed scanline EXR, so decodeExr is also checked on a file that
// OpenEXR's writer (and our encoder) did not produce. Channels must be given sorted by name.
struct ExrChannel {
  std::string name;
  std::vector<std::uint16_t> halves;  // width * height half bit patterns, top row first
};

Bytes handWrittenExr(int width, int height, const std::vector<ExrChannel>& channels) {
  Bytes out;
  auto raw = [&](const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    out.insert(out.end(), b, b + n);
  };
  auto i32 = [&](std::int32_t v) { raw(&v, 4); };  // EXR is little-endian, like the test hosts
  auto str = [&](const std::string& s) { raw(s.c_str(), s.size() + 1); };
  auto attr = [&](const std::string& name, const std::string& type, std::int32_t size) {
    str(name);
    str(type);
    i32(size);
  };
  const std::uint8_t magic[] = {0x76, 0x2f, 0x31, 0x01};
  raw(magic, 4);
  i32(2);  // version 2, single-part scanline

  std::int32_t chlistSize = 1;
  for (const auto& c : channels) chlistSize += static_cast<std::int32_t>(c.name.size() + 1 + 16);
  attr("channels", "chlist", chlistSize);
  for (const auto& c : channels) {
    str(c.name);
    i32(1);  // HALF
    const std::uint8_t linearAndReserved[4] = {0, 0, 0, 0};
    raw(linearAndReserved, 4);
    i32(1);
    i32(1);
  }
  out.push_back(0);
  attr("compression", "compression", 1);
  out.push_back(0);  // NO_COMPRESSION: one scanline per chunk
  for (const char* window : {"dataWindow", "displayWindow"}) {
    attr(window, "box2i", 16);
    i32(0);
    i32(0);
    i32(width - 1);
    i32(height - 1);
  }
  attr("lineOrder", "lineOrder", 1);
  out.push_back(0);
  const float one = 1.0f, zero = 0.0f;
  attr("pixelAspectRatio", "float", 4);
  raw(&one, 4);
  attr("screenWindowCenter", "v2f", 8);
  raw(&zero, 4);
  raw(&zero, 4);
  attr("screenWindowWidth", "float", 4);
  raw(&one, 4);
  out.push_back(0);  // end of header

  const std::int32_t lineBytes = static_cast<std::int32_t>(channels.size()) * width * 2;
  std::uint64_t offset = out.size() + 8 * static_cast<std::size_t>(height);
  for (int y = 0; y < height; ++y) {
    raw(&offset, 8);
    offset += 8 + static_cast<std::uint64_t>(lineBytes);
  }
  for (int y = 0; y < height; ++y) {
    i32(y);
    i32(lineBytes);
    for (const auto& c : channels)
      raw(c.halves.data() + static_cast<std::size_t>(y) * width, width * 2);
  }
  return out;
}

// Runs a command and returns what it printed (stdout and stderr).
std::string capture(const std::string& command) {
  std::string text;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return text;
  char buffer[4096];
  std::size_t n;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) text.append(buffer, n);
  ::pclose(pipe);
  return text;
}

}  // namespace

TEST(SrgbTest, RoundTripsAll256Values) {
  Image8 all{256, 1, {}};
  for (int v = 0; v < 256; ++v)
    for (int c = 0; c < 4; ++c) all.rgba.push_back(static_cast<std::uint8_t>(v));
  const Image8 back = epivol::toSrgb8(epivol::fromSrgb8(all));
  EXPECT_EQ(back.width, 256);
  EXPECT_EQ(back.height, 1);
  EXPECT_EQ(back.rgba, all.rgba);
}

TEST(SrgbTest, MatchesIecCurve) {
  // Expected codes from the IEC 61966-2-1 formulas evaluated in double precision by hand:
  // 0.5 -> 187.516, 0.18 -> 117.646, 0.002 (linear segment) -> 6.589, 1/255 -> 12.709.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ImageF linear{3, 1, {}, {}};
  linear.rgba = {0.5f, 0.18f, 0.002f, 0.5f, 1 / 255.0f, -1.0f, 2.0f, 1.5f, nan, 0.0f, 1.0f, -0.25f};
  const Image8 s = epivol::toSrgb8(linear);
  EXPECT_EQ(s.rgba[0], 188);
  EXPECT_EQ(s.rgba[1], 118);
  EXPECT_EQ(s.rgba[2], 7);
  EXPECT_EQ(s.rgba[3], 128) << "alpha is linear: 0.5 * 255 = 127.5 rounds up";
  EXPECT_EQ(s.rgba[4], 13);
  EXPECT_EQ(s.rgba[5], 0) << "negative clamps to 0";
  EXPECT_EQ(s.rgba[6], 255) << "over-range clamps to 255";
  EXPECT_EQ(s.rgba[7], 255) << "alpha clamps too";
  EXPECT_EQ(s.rgba[8], 0) << "NaN maps to black";
  EXPECT_EQ(s.rgba[10], 255);
  EXPECT_EQ(s.rgba[11], 0);

  // Decoding: 128 -> 0.2158605, 10 -> 0.0030353 (linear segment), 188 -> 0.5028865.
  const ImageF d = epivol::fromSrgb8(Image8{3, 1, {128, 10, 188, 51, 0, 0, 0, 0, 0, 0, 0, 0}});
  EXPECT_NEAR(d.rgba[0], 0.2158605, 1e-6);
  EXPECT_NEAR(d.rgba[1], 0.0030353, 1e-6);
  EXPECT_NEAR(d.rgba[2], 0.5028865, 1e-6);
  EXPECT_NEAR(d.rgba[3], 0.2, 1e-7) << "alpha is linear: 51 / 255";
  EXPECT_FALSE(d.hasDepth());
}

TEST(PngTest, RoundTripIsExact) {
  const Image8 image = randomImage8(37, 23, 7);
  const Bytes png = epivol::encodePng(image);
  ASSERT_GE(png.size(), 8u);
  EXPECT_EQ(0, std::memcmp(png.data(), "\x89PNG\r\n\x1a\n", 8));
  const Image8 back = epivol::decodePng(png);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.rgba, image.rgba);
}

TEST(PngTest, BadBytesThrowError) {
  EXPECT_THROW(epivol::decodePng({}), Error);
  const Image8 garbage = randomImage8(16, 16, 3);
  EXPECT_THROW(epivol::decodePng(garbage.rgba), Error);
  const Bytes png = epivol::encodePng(randomImage8(32, 32, 4));
  for (std::size_t keep : {std::size_t{8}, std::size_t{30}, png.size() / 2})
    EXPECT_THROW(epivol::decodePng(std::span(png.data(), keep)), Error) << "kept " << keep;
  EXPECT_THROW(epivol::encodePng(Image8{}), Error);
  EXPECT_THROW(epivol::encodePng(Image8{2, 2, {1, 2, 3}}), Error);
}

TEST(ExrTest, RoundTripWithinHalfPrecision) {
  // 300 rows span two 256-row decoding bands, the second one partial.
  const ImageF image = randomImageF(19, 300, true, 11);
  const ImageF back = epivol::decodeExr(epivol::encodeExr(image, true));
  ASSERT_EQ(back.width, 19);
  ASSERT_EQ(back.height, 300);
  ASSERT_EQ(back.rgba.size(), image.rgba.size());
  for (std::size_t i = 0; i < image.rgba.size(); ++i) {
    // Rounding to half (11 significant bits) is off by at most 2^-11 relative; below the
    // smallest normal half (6.1e-5) the step is absolute, 2^-24, so allow half of that.
    const float v = image.rgba[i];
    EXPECT_NEAR(back.rgba[i], v, std::max(std::abs(v) * 0x1p-11f, 0x1p-25f)) << "value " << i;
  }
  ASSERT_TRUE(back.hasDepth());
  EXPECT_EQ(back.depth, image.depth) << "Z is stored as 32-bit float, so it must be exact";
}

TEST(ExrTest, DepthOnlyWhenRequestedAndPresent) {
  const ImageF withDepth = randomImageF(4, 3, true, 5);
  EXPECT_FALSE(epivol::decodeExr(epivol::encodeExr(withDepth, false)).hasDepth());
  const ImageF noDepth = randomImageF(4, 3, false, 5);
  EXPECT_FALSE(epivol::decodeExr(epivol::encodeExr(noDepth, true)).hasDepth());
}

TEST_F(ImageFileTest, ExrheaderSeesHalfRgbaFloatZAndZip) {
  if (std::system("command -v exrheader >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "exrheader (Debian package openexr) is not installed";
  const fs::path file = dir_ / "view.exr";
  epivol::writeImage(file, randomImageF(8, 4, true, 2), true);
  const std::string header = capture("exrheader '" + file.string() + "'");
  for (const char* channel : {"R", "G", "B", "A"})
    EXPECT_NE(header.find(std::string(channel) + ", 16-bit floating-point"), std::string::npos)
        << channel << " missing or not half in:\n"
        << header;
  EXPECT_NE(header.find("Z, 32-bit floating-point"), std::string::npos) << header;
  EXPECT_NE(header.find("zip, multi-scanline blocks"), std::string::npos) << header;
  EXPECT_NE(header.find("(0 0) - (7 3)"), std::string::npos) << "data window:\n" << header;
}

TEST(ExrTest, DecodesRgbFileWithoutAlphaOrDepth) {
  // Half bit patterns: 0x3C00 = 1, 0x3800 = 0.5, 0x4000 = 2, 0x3400 = 0.25, 0xC000 = -2.
  const Bytes file = handWrittenExr(2, 2,
                                    {{"B", {0x3C00, 0x3800, 0x4000, 0x3400}},
                                     {"G", {0x3400, 0x3C00, 0x0000, 0xC000}},
                                     {"R", {0x4000, 0x0000, 0x3800, 0x3C00}}});
  const ImageF image = epivol::decodeExr(file);
  ASSERT_EQ(image.width, 2);
  ASSERT_EQ(image.height, 2);
  const std::vector<float> expected = {2.0f, 0.25f, 1.0f, 1.0f, 0.0f, 1.0f,  0.5f,  1.0f,
                                       0.5f, 0.0f,  2.0f, 1.0f, 1.0f, -2.0f, 0.25f, 1.0f};
  EXPECT_EQ(image.rgba, expected) << "row 0 is the file's first scanline; missing A reads as 1";
  EXPECT_FALSE(image.hasDepth());
}

TEST(ExrTest, RejectsFileWithoutRgb) {
  const Bytes file = handWrittenExr(2, 1, {{"Y", {0x3C00, 0x3C00}}});
  try {
    epivol::decodeExr(file);
    FAIL() << "a luminance-only file decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'R'"), std::string::npos) << e.what();
  }
}

TEST(ExrTest, BadBytesThrowError) {
  EXPECT_THROW(epivol::decodeExr({}), Error);
  EXPECT_THROW(epivol::decodeExr(randomImage8(16, 16, 9).rgba), Error);
  const Bytes exr = epivol::encodeExr(randomImageF(16, 40, true, 3), true);
  // Every cut loses part of the header, the offset table or a compressed block.
  for (std::size_t keep = 0; keep < exr.size(); keep += 7)
    EXPECT_THROW(epivol::decodeExr(std::span(exr.data(), keep)), Error) << "kept " << keep;
  // A corrupted byte may still decode (a flipped mantissa bit is valid data), but it must never
  // fail any other way than with epivol::Error.
  std::mt19937 rng(17);
  for (int trial = 0; trial < 300; ++trial) {
    Bytes bad = exr;
    bad[rng() % bad.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
    try {
      epivol::decodeExr(bad);
    } catch (const Error&) {
    } catch (const std::exception& e) {
      ADD_FAILURE() << "trial " << trial << " threw a non-epivol exception: " << e.what();
    }
  }
}

TEST_F(ImageFileTest, AtomicWriteReplacesFileAndLeavesNoTemp) {
  const fs::path file = dir_ / "quilt.png";
  const Bytes first(1000, 1), second = {9, 8, 7};
  epivol::writeFileAtomic(file, first);
  EXPECT_EQ(epivol::readFile(file), first);
  epivol::writeFileAtomic(file, second);
  EXPECT_EQ(epivol::readFile(file), second) << "a shorter file must fully replace the longer";
  epivol::writeFileAtomic(file, Bytes{});
  EXPECT_TRUE(epivol::readFile(file).empty());
  EXPECT_EQ(entries(), std::vector<std::string>{"quilt.png"});
}

TEST_F(ImageFileTest, AtomicWriteFailureNamesPathAndLeavesNoTemp) {
  const fs::path missing = dir_ / "no-such-dir" / "view.png";
  try {
    epivol::writeFileAtomic(missing, Bytes{1, 2, 3});
    FAIL() << "wrote into a missing folder";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(std::strerror(ENOENT)), std::string::npos) << e.what();
  }
  // The temp file is created, but the rename onto a non-empty directory fails.
  const fs::path occupied = dir_ / "occupied";
  fs::create_directories(occupied / "child");
  EXPECT_THROW(epivol::writeFileAtomic(occupied, Bytes{1, 2, 3}), Error);
  EXPECT_EQ(entries(), std::vector<std::string>{"occupied"});
}

TEST_F(ImageFileTest, ReadFileErrorNamesPath) {
  const fs::path missing = dir_ / "absent.exr";
  try {
    epivol::readFile(missing);
    FAIL() << "read a missing file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }
}

TEST_F(ImageFileTest, WriteAndReadImageByExtension) {
  // Linear values that are exact sRGB codes survive the 8-bit PNG unchanged.
  const ImageF exact = epivol::fromSrgb8(randomImage8(5, 4, 21));
  epivol::writeImage(dir_ / "view.PNG", exact);
  const ImageF png = epivol::readImage(dir_ / "view.PNG");
  EXPECT_EQ(epivol::toSrgb8(png).rgba, epivol::toSrgb8(exact).rgba);
  EXPECT_FALSE(png.hasDepth());

  const ImageF hdr = randomImageF(5, 4, true, 22);
  epivol::writeImage(dir_ / "view.Exr", hdr, true);
  const ImageF exr = epivol::readImage(dir_ / "view.Exr");
  EXPECT_EQ(exr.depth, hdr.depth);
  EXPECT_NEAR(exr.rgba[5], hdr.rgba[5], std::abs(hdr.rgba[5]) * 0x1p-11f + 0x1p-25f);

  for (const char* name : {"view.jpg", "view"}) {
    try {
      epivol::writeImage(dir_ / name, hdr);
      FAIL() << "wrote " << name;
    } catch (const Error& e) {
      const std::string expected = fs::path(name).has_extension() ? "'.jpg'" : "(none)";
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(epivol::readImage(dir_ / "view.tiff"), Error);
  EXPECT_EQ(entries(), (std::vector<std::string>{"view.Exr", "view.PNG"}));
}
