#pragma once
// Image-quality metrics of thesis 4.2, on the CPU in double precision, on 8-bit sRGB images.
// MSE and PSNR are over R, G, B (peak 255); SSIM (Wang et al. 2004: 11x11 Gaussian window,
// sigma 1.5, K1 = 0.01, K2 = 0.03) and PSNR-HVS-M (Ponomarenko et al. 2007) are on luma
// Y = 0.299 R + 0.587 G + 0.114 B. Identical images give mse 0 and psnr/psnr_hvs_m +inf.
#include <limits>
#include <vector>

#include "epivol/Image.h"

namespace epivol {

struct Quality {
  double mse = 0;
  double psnr_db = std::numeric_limits<double>::infinity();
  double ssim = 1;
  double psnr_hvs_m_db = std::numeric_limits<double>::infinity();
};

double mse(const Image8& test, const Image8& reference);
double psnr(const Image8& test, const Image8& reference);  // 10 log10(255^2 / mse)
double ssim(const Image8& test, const Image8& reference);
double psnrHvsM(const Image8& test, const Image8& reference);
// All four; throws epivol::Error when the sizes differ.
Quality compareImages(const Image8& test, const Image8& reference);

// Per-pixel |test - reference| of R, G, B, scaled by `gain` and clamped, alpha 255.
Image8 absoluteErrorMap(const Image8& test, const Image8& reference, double gain = 1.0);

struct Aggregate {
  double mean = 0, min = 0, max = 0;
};
// Mean, min and max of values; infinities (identical images) are kept in min/max and make the
// mean infinite only when every value is infinite (finite values are averaged otherwise, and the
// count of infinite ones is the caller's to report).
Aggregate aggregate(const std::vector<double>& values);

}  // namespace epivol
