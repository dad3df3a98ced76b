#include "epivol/Metrics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>

#include "epivol/Error.h"

using epivol::Error;
using epivol::Image8;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Grey image (R = G = B, so luma equals the value) from a function of the pixel.
Image8 grey(int width, int height, const std::function<int(int, int)>& value) {
  Image8 image{width, height, {}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const auto v = static_cast<std::uint8_t>(std::clamp(value(x, y), 0, 255));
      image.rgba.insert(image.rgba.end(), {v, v, v, 255});
    }
  return image;
}

Image8 randomImage(int width, int height, int lo, int hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(lo, hi);
  Image8 image{width, height, {}};
  image.rgba.resize(static_cast<std::size_t>(width) * height * 4);
  for (auto& v : image.rgba) v = static_cast<std::uint8_t>(byte(rng));
  return image;
}

// Adds rounded Gaussian noise of the given sigma to R, G and B.
Image8 withNoise(Image8 image, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  for (std::size_t i = 0; i < image.rgba.size(); ++i)
    if (i % 4 != 3)
      image.rgba[i] = static_cast<std::uint8_t>(
          std::clamp<long>(image.rgba[i] + std::lround(noise(rng)), 0, 255));
  return image;
}

}  // namespace

TEST(MetricsTest, IdenticalImages) {
  const Image8 image = randomImage(40, 30, 0, 255, 1);
  const epivol::Quality q = epivol::compareImages(image, image);
  EXPECT_EQ(q.mse, 0.0);
  EXPECT_EQ(q.psnr_db, kInf);
  // Both halves of every SSIM ratio are computed by the same operations, so exactly 1.
  EXPECT_EQ(q.ssim, 1.0);
  EXPECT_EQ(q.psnr_hvs_m_db, kInf);
}

TEST(MetricsTest, ConstantOffsetMseAndPsnr) {
  const Image8 reference = randomImage(33, 17, 0, 245, 2);
  Image8 test = reference;
  std::mt19937 rng(3);
  for (std::size_t i = 0; i < test.rgba.size(); ++i)
    test.rgba[i] = i % 4 == 3 ? static_cast<std::uint8_t>(rng()) : test.rgba[i] + 10;
  // Every R, G, B differs by 10 and alpha (randomised above) is not part of the metric.
  EXPECT_DOUBLE_EQ(epivol::mse(test, reference), 100.0);
  EXPECT_NEAR(epivol::psnr(test, reference), 10 * std::log10(65025.0 / 100.0), 1e-12);
  EXPECT_DOUBLE_EQ(epivol::mse(reference, test), 100.0) << "symmetric";
}

TEST(MetricsTest, SsimOfConstantOffsetIsTheLuminanceTerm) {
  // Constant images: both variances and the covariance are 0, so the contrast-structure factor
  // is C2 / C2 = 1 and SSIM = (2 mu1 mu2 + C1) / (mu1^2 + mu2^2 + C1), C1 = (0.01 * 255)^2.
  const double c1 = 2.55 * 2.55;
  const double expected = (2 * 100.0 * 110.0 + c1) / (100.0 * 100.0 + 110.0 * 110.0 + c1);
  // 32x32 uses the 11x11 window; 5x7 exercises the window shrunk to the image size.
  for (const auto& [w, h] : {std::pair{32, 32}, std::pair{5, 7}}) {
    const Image8 a = grey(w, h, [](int, int) { return 100; });
    const Image8 b = grey(w, h, [](int, int) { return 110; });
    // E[x^2] - mu^2 leaves rounding noise of order 1e-12 in the variances, against C2 = 58.5.
    EXPECT_NEAR(epivol::ssim(a, b), expected, 1e-12) << w << "x" << h;
  }
}

TEST(MetricsTest, SsimOfShiftedGratingFollowsItsCorrelation) {
  // A vertical-stripe grating of period 8 px and amplitude 100, shifted horizontally. Means and
  // contrasts stay about equal, so SSIM is about its structure term, the correlation cos(2 pi s
  // / 8) (+ C2 = 58.5 against 2 sigma^2 = 10000): 0.707 for s = 1, 0 for s = 2. Local windows
  // see slightly different contrasts in the two images, which only lowers SSIM, and rounding to
  // 8 bits moves it by well under 0.01; hence the bounds below.
  auto grating = [](int shift) {
    return grey(64, 64, [shift](int x, int) {
      return static_cast<int>(
          std::lround(128 + 100 * std::sin(std::numbers::pi * (x + shift) / 4)));
    });
  };
  const double oneStep = epivol::ssim(grating(1), grating(0));
  EXPECT_LT(oneStep, 0.71);
  EXPECT_GT(oneStep, 0.60);
  EXPECT_NEAR(epivol::ssim(grating(2), grating(0)), 0.0, 0.05);
}

TEST(MetricsTest, GaussianNoisePsnr) {
  // Mid-grey base and sigma 8: clamping would need a 16-sigma draw, so the noise is unbiased.
  // Expected mse is sigma^2 + 1/12 (the rounding to integers), 0.006 dB from sigma^2; over
  // 3 * 256^2 samples the estimate's spread is sqrt(2 / N) = 0.3 %, 0.014 dB. 0.3 dB thus
  // allows 20x the spread and still catches averaging over alpha too (1.25 dB).
  const double sigma = 8;
  const Image8 reference = grey(256, 256, [](int, int) { return 128; });
  const Image8 noisy = withNoise(reference, sigma, 42);
  EXPECT_NEAR(epivol::psnr(noisy, reference), 10 * std::log10(65025 / (sigma * sigma)), 0.3);
}

TEST(MetricsTest, PsnrHvsMFallsWithNoise) {
  const Image8 reference = grey(64, 64, [](int x, int y) {
    return static_cast<int>(std::lround(128 + 60 * std::sin(x / 5.0) * std::cos(y / 7.0)));
  });
  EXPECT_EQ(epivol::psnrHvsM(reference, reference), kInf);
  const double light = epivol::psnrHvsM(withNoise(reference, 2, 5), reference);
  const double heavy = epivol::psnrHvsM(withNoise(reference, 8, 6), reference);
  EXPECT_TRUE(std::isfinite(light));
  // Four times the noise amplitude costs 12 dB of plain PSNR; masking hides more of the weaker
  // noise, so PSNR-HVS-M falls at least as far. Half of that is demanded.
  EXPECT_GT(light, heavy + 6);
}

TEST(MetricsTest, PsnrHvsMOfBlockDcErrorByHand) {
  // +-10 in 16-px bands aligned to the 8x8 blocks: each block's error is a pure DC difference of
  // 8 * 10 = 80 (orthonormal DCT), weighted by CSF(0,0) = 1.608443 and never masked, averaged
  // over 64 coefficients: S = (80 * 1.608443)^2 / 64.
  const Image8 flat = grey(64, 64, [](int, int) { return 128; });
  const Image8 bands = grey(64, 64, [](int x, int) { return (x / 16) % 2 ? 138 : 118; });
  const double s = std::pow(80 * 1.608443, 2) / 64;
  EXPECT_NEAR(epivol::psnrHvsM(bands, flat), 10 * std::log10(65025 / s), 1e-9);
}

TEST(MetricsTest, PsnrHvsMPenalisesHighFrequencyNoiseLess) {
  // Equal-MSE errors (every pixel off by exactly 10): a checkerboard (the highest spatial
  // frequency, CSF weights ~0.25 and strongly masked by its own energy) against block-aligned
  // bands (DC error, CSF weight 1.61, never masked). Plain PSNR cannot tell them apart; the CSF
  // ratio alone is worth ~16 dB, and masking adds more, so demand at least 10 dB.
  const Image8 flat = grey(64, 64, [](int, int) { return 128; });
  const Image8 checker = grey(64, 64, [](int x, int y) { return (x + y) % 2 ? 138 : 118; });
  const Image8 bands = grey(64, 64, [](int x, int) { return (x / 16) % 2 ? 138 : 118; });
  ASSERT_DOUBLE_EQ(epivol::mse(checker, flat), 100.0);
  ASSERT_DOUBLE_EQ(epivol::mse(bands, flat), 100.0);
  EXPECT_GT(epivol::psnrHvsM(checker, flat), epivol::psnrHvsM(bands, flat) + 10);
}

TEST(MetricsTest, MatchesTranscriptionOfReferenceCode) {
  // Expected values come from a separate, literal Python transcription of the authors' MATLAB
  // code (ssim_index.m with a non-separable 2-D window and 'valid' filter2; psnrhvsm.m with the
  // DCT from its definition and MATLAB's n - 1 variance), run on these same bytes. Both sides
  // work in double precision, so they must agree far below any visible difference: 1e-9.
  std::uint32_t state = 1;  // a fixed LCG, so the bytes do not depend on the standard library
  auto next = [&] {
    state = (1103515245u * state + 12345u) & 0x7fffffffu;
    return static_cast<int>((state >> 16) & 255u);
  };
  Image8 a{29, 21, {}}, b{29, 21, {}};
  for (int i = 0; i < 29 * 21 * 4; ++i) {
    const int v = next();
    a.rgba.push_back(static_cast<std::uint8_t>(v));
    b.rgba.push_back(static_cast<std::uint8_t>(std::clamp(v + next() % 41 - 20, 0, 255)));
  }
  EXPECT_NEAR(epivol::ssim(a, b), 0.9876539358184852, 1e-9);
  EXPECT_NEAR(epivol::psnrHvsM(a, b), 37.9716764037108, 1e-9);
}

TEST(MetricsTest, PsnrHvsMSmallImageFallsBackToLumaPsnr) {
  // 5x5 holds no 8x8 block: the metric is plain PSNR of luma.
  const Image8 a = grey(5, 5, [](int, int) { return 100; });
  const Image8 b = grey(5, 5, [](int x, int) { return x == 0 ? 110 : 100; });  // mse 100 / 5
  EXPECT_NEAR(epivol::psnrHvsM(a, b), 10 * std::log10(65025 / 20.0), 1e-12);
}

TEST(MetricsTest, SizeMismatchThrows) {
  const Image8 a = randomImage(8, 8, 0, 255, 7);
  const Image8 b = randomImage(8, 9, 0, 255, 7);
  try {
    epivol::compareImages(a, b);
    FAIL() << "compared images of different sizes";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("8x9"), std::string::npos) << e.what();
  }
  EXPECT_THROW(epivol::mse(a, b), Error);
  EXPECT_THROW(epivol::ssim(a, b), Error);
  EXPECT_THROW(epivol::psnrHvsM(a, b), Error);
  EXPECT_THROW(epivol::absoluteErrorMap(a, b), Error);
  EXPECT_THROW(epivol::mse(Image8{}, Image8{}), Error);
}

TEST(MetricsTest, AbsoluteErrorMap) {
  const Image8 test{2, 1, {10, 200, 50, 0, 0, 0, 255, 17}};
  const Image8 reference{2, 1, {13, 100, 50, 99, 255, 0, 0, 200}};
  EXPECT_EQ(epivol::absoluteErrorMap(test, reference).rgba,
            (std::vector<std::uint8_t>{3, 100, 0, 255, 255, 0, 255, 255}));
  // Gain 4 clamps 100 * 4 and 255 * 4 to 255; 3 * 4 = 12.
  EXPECT_EQ(epivol::absoluteErrorMap(test, reference, 4.0).rgba,
            (std::vector<std::uint8_t>{12, 255, 0, 255, 255, 0, 255, 255}));
  EXPECT_THROW(epivol::absoluteErrorMap(test, reference, -1.0), Error);
}

TEST(MetricsTest, Aggregate) {
  const epivol::Aggregate plain = epivol::aggregate({31.0, 35.0, 33.0});
  EXPECT_DOUBLE_EQ(plain.mean, 33.0);
  EXPECT_EQ(plain.min, 31.0);
  EXPECT_EQ(plain.max, 35.0);
  // One identical view: infinite max, mean over the finite values.
  const epivol::Aggregate mixed = epivol::aggregate({30.0, kInf, 40.0});
  EXPECT_DOUBLE_EQ(mixed.mean, 35.0);
  EXPECT_EQ(mixed.min, 30.0);
  EXPECT_EQ(mixed.max, kInf);
  const epivol::Aggregate allInf = epivol::aggregate({kInf, kInf});
  EXPECT_EQ(allInf.mean, kInf);
  EXPECT_EQ(allInf.min, kInf);
  EXPECT_TRUE(std::isnan(epivol::aggregate({}).mean));
}
