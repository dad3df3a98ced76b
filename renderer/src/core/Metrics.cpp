#include "epivol/Metrics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string>

#include "epivol/Error.h"

namespace epivol {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPeak = 255;

void requireComparable(const char* function, const Image8& test, const Image8& reference) {
  for (const Image8* image : {&test, &reference}) {
    const std::size_t expected = static_cast<std::size_t>(std::max(image->width, 0)) *
                                 static_cast<std::size_t>(std::max(image->height, 0)) * 4;
    if (image->width <= 0 || image->height <= 0 || image->rgba.size() != expected)
      throw Error(std::string(function) + ": bad image " + std::to_string(image->width) + "x" +
                  std::to_string(image->height) + " with " + std::to_string(image->rgba.size()) +
                  " bytes");
  }
  if (test.width != reference.width || test.height != reference.height)
    throw Error(std::string(function) + ": image sizes differ (test " + std::to_string(test.width) +
                "x" + std::to_string(test.height) + ", reference " +
                std::to_string(reference.width) + "x" + std::to_string(reference.height) + ")");
}

double psnrFromMse(double mse) { return mse == 0 ? kInf : 10 * std::log10(kPeak * kPeak / mse); }

// Luma of the 8-bit (sRGB-encoded) values, as the reference implementations of SSIM and
// PSNR-HVS-M use on colour input.
struct Plane {
  int width = 0;
  int height = 0;
  std::vector<double> v;
  double at(int x, int y) const { return v[static_cast<std::size_t>(y) * width + x]; }
};

Plane luma(const Image8& image) {
  Plane p{image.width, image.height, {}};
  p.v.resize(static_cast<std::size_t>(image.width) * image.height);
  for (std::size_t i = 0; i < p.v.size(); ++i) {
    const std::uint8_t* px = image.rgba.data() + i * 4;
    p.v[i] = 0.299 * px[0] + 0.587 * px[1] + 0.114 * px[2];
  }
  return p;
}

double mseOf(const Image8& test, const Image8& reference) {
  double sum = 0;
  for (std::size_t i = 0; i < test.rgba.size(); i += 4)
    for (std::size_t c = 0; c < 3; ++c) {
      const double d = static_cast<double>(test.rgba[i + c]) - reference.rgba[i + c];
      sum += d * d;
    }
  return sum / (static_cast<double>(test.rgba.size() / 4) * 3);
}

// Normalised 1-D Gaussian of `size` taps, sigma 1.5, centred between taps for even sizes. The
// 2-D window of Wang et al. is the outer product of two of these.
std::vector<double> gaussianTaps(int size) {
  constexpr double kSigma = 1.5;
  std::vector<double> taps(static_cast<std::size_t>(size));
  const double centre = (size - 1) / 2.0;
  double sum = 0;
  for (int i = 0; i < size; ++i) {
    const double d = i - centre;
    taps[static_cast<std::size_t>(i)] = std::exp(-d * d / (2 * kSigma * kSigma));
    sum += taps[static_cast<std::size_t>(i)];
  }
  for (double& t : taps) t /= sum;
  return taps;
}

// SSIM as in Wang et al.'s ssim_index.m: Gaussian-weighted local statistics at every "valid"
// window position (the window never leaves the image, no padding), averaged over the map. An
// image narrower or shorter than 11 pixels uses a window as wide or as tall as the image in
// that dimension (still sigma 1.5), so small views get one score instead of none.
double ssimOfLuma(const Plane& a, const Plane& b) {
  constexpr double kC1 = (0.01 * kPeak) * (0.01 * kPeak);
  constexpr double kC2 = (0.03 * kPeak) * (0.03 * kPeak);
  const int winW = std::min(11, a.width);
  const int winH = std::min(11, a.height);
  const std::vector<double> gx = gaussianTaps(winW);
  const std::vector<double> gy = gaussianTaps(winH);
  const int outW = a.width - winW + 1;
  const int outH = a.height - winH + 1;

  // The window is separable: filter rows first, keeping the five moments each output needs.
  enum { kA, kB, kAA, kBB, kAB, kMoments };
  std::vector<std::array<double, kMoments>> rows(static_cast<std::size_t>(outW) * a.height);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < outW; ++x) {
      std::array<double, kMoments> m{};
      for (int i = 0; i < winW; ++i) {
        const double w = gx[static_cast<std::size_t>(i)];
        const double va = a.at(x + i, y);
        const double vb = b.at(x + i, y);
        m[kA] += w * va;
        m[kB] += w * vb;
        m[kAA] += w * va * va;
        m[kBB] += w * vb * vb;
        m[kAB] += w * va * vb;
      }
      rows[static_cast<std::size_t>(y) * outW + x] = m;
    }

  double sum = 0;
  for (int y = 0; y < outH; ++y)
    for (int x = 0; x < outW; ++x) {
      std::array<double, kMoments> m{};
      for (int j = 0; j < winH; ++j) {
        const auto& r = rows[static_cast<std::size_t>(y + j) * outW + x];
        for (int k = 0; k < kMoments; ++k) m[k] += gy[static_cast<std::size_t>(j)] * r[k];
      }
      const double muAB = m[kA] * m[kB];
      const double muAA = m[kA] * m[kA];
      const double muBB = m[kB] * m[kB];
      const double varA = m[kAA] - muAA;
      const double varB = m[kBB] - muBB;
      const double cov = m[kAB] - muAB;
      sum += ((2 * muAB + kC1) * (2 * cov + kC2)) / ((muAA + muBB + kC1) * (varA + varB + kC2));
    }
  return sum / (static_cast<double>(outW) * outH);
}

// PSNR-HVS-M (Ponomarenko et al., "On between-coefficient contrast masking of DCT basis
// functions", VPQM 2007), following the authors' psnrhvsm.m: non-overlapping 8x8 blocks (step 8;
// a right or bottom border narrower than a block is left out, as there), orthonormal DCT-II,
// DCT differences reduced by the contrast-masking threshold (DC excepted) and weighted by the
// CSF. The tables are the published ones; both derive from the JPEG luminance quantisation
// table Q (CSF = 25.735 / Q, mask = (10 / Q)^2).
constexpr double kCsf[8][8] = {
    {1.608443, 2.339554, 2.573509, 1.608443, 1.072295, 0.643377, 0.504610, 0.421887},
    {2.144591, 2.144591, 1.838221, 1.354478, 0.989811, 0.443708, 0.428918, 0.467911},
    {1.838221, 1.979622, 1.608443, 1.072295, 0.643377, 0.451493, 0.372972, 0.459555},
    {1.838221, 1.513829, 1.169777, 0.887417, 0.504610, 0.295806, 0.321689, 0.415082},
    {1.429727, 1.169777, 0.695543, 0.459555, 0.378457, 0.236102, 0.249855, 0.334222},
    {1.072295, 0.735288, 0.467911, 0.402111, 0.317717, 0.247453, 0.227744, 0.279729},
    {0.525206, 0.402111, 0.329937, 0.295806, 0.249855, 0.212687, 0.214459, 0.254803},
    {0.357432, 0.279729, 0.270896, 0.262603, 0.229778, 0.257351, 0.249855, 0.259950},
};
constexpr double kMask[8][8] = {
    {0.390625, 0.826446, 1.000000, 0.390625, 0.173611, 0.062500, 0.038447, 0.026874},
    {0.694444, 0.694444, 0.510204, 0.277008, 0.147929, 0.029727, 0.027778, 0.033058},
    {0.510204, 0.591716, 0.390625, 0.173611, 0.062500, 0.030779, 0.021004, 0.031888},
    {0.510204, 0.346021, 0.206612, 0.118906, 0.038447, 0.013212, 0.015625, 0.026015},
    {0.308642, 0.206612, 0.073046, 0.031888, 0.021626, 0.008417, 0.009426, 0.016866},
    {0.173611, 0.081633, 0.033058, 0.024414, 0.015242, 0.009246, 0.007831, 0.011815},
    {0.041649, 0.024414, 0.016437, 0.013212, 0.009426, 0.006830, 0.006944, 0.009803},
    {0.019290, 0.011815, 0.011080, 0.010412, 0.007972, 0.010000, 0.009426, 0.010203},
};

using Block = std::array<std::array<double, 8>, 8>;

Block dct8x8(const Block& in) {
  static const Block basis = [] {
    Block c{};
    for (int k = 0; k < 8; ++k)
      for (int n = 0; n < 8; ++n)
        c[k][n] =
            (k == 0 ? std::sqrt(1.0 / 8) : 0.5) * std::cos(std::numbers::pi * (2 * n + 1) * k / 16);
    return c;
  }();
  Block rows{};  // basis * in
  for (int k = 0; k < 8; ++k)
    for (int x = 0; x < 8; ++x)
      for (int n = 0; n < 8; ++n) rows[k][x] += basis[k][n] * in[n][x];
  Block out{};  // (basis * in) * basis^T
  for (int k = 0; k < 8; ++k)
    for (int l = 0; l < 8; ++l)
      for (int x = 0; x < 8; ++x) out[k][l] += rows[k][x] * basis[l][x];
  return out;
}

// The reference's vari(): sample variance (n - 1) times the sample count.
double scaledVariance(const Block& b, int y0, int x0, int size) {
  double sum = 0, sumSq = 0;
  for (int y = y0; y < y0 + size; ++y)
    for (int x = x0; x < x0 + size; ++x) {
      sum += b[y][x];
      sumSq += b[y][x] * b[y][x];
    }
  const double n = size * size;
  return (sumSq - sum * sum / n) / (n - 1) * n;
}

// The masking strength E_norm of the paper: masked AC energy, scaled down for blocks whose
// variance comes from an edge (quadrant variances small) rather than texture.
double maskingStrength(const Block& pixels, const Block& coeffs) {
  double energy = 0;
  for (int k = 0; k < 8; ++k)
    for (int l = 0; l < 8; ++l)
      if (k != 0 || l != 0) energy += coeffs[k][l] * coeffs[k][l] * kMask[k][l];
  double texture = scaledVariance(pixels, 0, 0, 8);
  if (texture != 0)
    texture = (scaledVariance(pixels, 0, 0, 4) + scaledVariance(pixels, 0, 4, 4) +
               scaledVariance(pixels, 4, 0, 4) + scaledVariance(pixels, 4, 4, 4)) /
              texture;
  return std::sqrt(energy * texture) / 32;
}

// Images smaller than one 8x8 block fall back to plain PSNR on luma: there is no block to
// transform, and luma PSNR is what PSNR-HVS-M reduces to without CSF and masking.
double psnrHvsMOfLuma(const Plane& a, const Plane& b) {
  if (a.width < 8 || a.height < 8) {
    double sum = 0;
    for (std::size_t i = 0; i < a.v.size(); ++i) sum += (a.v[i] - b.v[i]) * (a.v[i] - b.v[i]);
    return psnrFromMse(sum / static_cast<double>(a.v.size()));
  }
  double weighted = 0;
  std::size_t count = 0;
  for (int y0 = 0; y0 + 8 <= a.height; y0 += 8)
    for (int x0 = 0; x0 + 8 <= a.width; x0 += 8) {
      Block pa, pb;
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) {
          pa[y][x] = a.at(x0 + x, y0 + y);
          pb[y][x] = b.at(x0 + x, y0 + y);
        }
      const Block ca = dct8x8(pa);
      const Block cb = dct8x8(pb);
      const double mask = std::max(maskingStrength(pa, ca), maskingStrength(pb, cb));
      for (int k = 0; k < 8; ++k)
        for (int l = 0; l < 8; ++l) {
          double u = std::abs(ca[k][l] - cb[k][l]);
          if (k != 0 || l != 0) u = std::max(0.0, u - mask / kMask[k][l]);
          weighted += (u * kCsf[k][l]) * (u * kCsf[k][l]);
          ++count;
        }
    }
  // Differences that all fall below the masking threshold are invisible: +inf, like identity
  // (the reference returns its "infinite" 100000 there too).
  return psnrFromMse(weighted / static_cast<double>(count));
}

}  // namespace

double mse(const Image8& test, const Image8& reference) {
  requireComparable("mse", test, reference);
  return mseOf(test, reference);
}

double psnr(const Image8& test, const Image8& reference) {
  requireComparable("psnr", test, reference);
  return psnrFromMse(mseOf(test, reference));
}

double ssim(const Image8& test, const Image8& reference) {
  requireComparable("ssim", test, reference);
  return ssimOfLuma(luma(test), luma(reference));
}

double psnrHvsM(const Image8& test, const Image8& reference) {
  requireComparable("psnrHvsM", test, reference);
  return psnrHvsMOfLuma(luma(test), luma(reference));
}

Quality compareImages(const Image8& test, const Image8& reference) {
  requireComparable("compareImages", test, reference);
  const Plane a = luma(test);
  const Plane b = luma(reference);
  Quality q;
  q.mse = mseOf(test, reference);
  q.psnr_db = psnrFromMse(q.mse);
  q.ssim = ssimOfLuma(a, b);
  q.psnr_hvs_m_db = psnrHvsMOfLuma(a, b);
  return q;
}

Image8 absoluteErrorMap(const Image8& test, const Image8& reference, double gain) {
  requireComparable("absoluteErrorMap", test, reference);
  if (!(gain >= 0) || !std::isfinite(gain))
    throw Error("absoluteErrorMap: gain must be finite and >= 0 (got " + std::to_string(gain) +
                ")");
  Image8 out;
  out.width = test.width;
  out.height = test.height;
  out.rgba.resize(test.rgba.size());
  for (std::size_t i = 0; i < test.rgba.size(); i += 4) {
    for (std::size_t c = 0; c < 3; ++c) {
      const double e =
          std::abs(static_cast<double>(test.rgba[i + c]) - reference.rgba[i + c]) * gain;
      out.rgba[i + c] = static_cast<std::uint8_t>(std::lround(std::min(e, kPeak)));
    }
    out.rgba[i + 3] = 255;
  }
  return out;
}

// No values give NaN throughout: there is no statistic to report, and NaN cannot be mistaken
// for a score.
Aggregate aggregate(const std::vector<double>& values) {
  if (values.empty()) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan};
  }
  Aggregate a{0, values.front(), values.front()};
  double finiteSum = 0;
  std::size_t finiteCount = 0;
  for (double v : values) {
    a.min = std::min(a.min, v);
    a.max = std::max(a.max, v);
    if (std::isfinite(v)) {
      finiteSum += v;
      ++finiteCount;
    }
  }
  a.mean = finiteCount > 0 ? finiteSum / static_cast<double>(finiteCount) : values.front();
  return a;
}

}  // namespace epivol
