#pragma once
// Measuring a pipeline the way the thesis did (chapter 4): frame times as medians after a
// warm-up, and image quality per view against a brute-force reference.
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "epivol/Image.h"
#include "epivol/Metrics.h"
#include "epivol/Renderer.h"

namespace epivol::bench {

double median(std::vector<double> v);

struct TimedRun {
  std::vector<double> cpuMs, gpuMs;
  std::map<std::string, std::vector<double>> stagesMs;
  FrameStats last;
  void add(const FrameStats& f);
};

// One warm-up frame, then `frames` timed frames, appended to `run`.
void timeFrames(Renderer& renderer, Renderer::SceneId scene, const CameraRail& rail,
                const RenderOptions& options, int frames, TimedRun& run);

// Every view of the last frame as 8-bit sRGB (what PNG files hold).
std::vector<Image8> readViews8(Renderer& renderer, int views);

struct ViewQuality {
  Quality q;
  double holeFraction = 0;  // pixels empty in the test but covered in the reference
};

struct QualityReport {
  std::vector<ViewQuality> perView;
  Aggregate psnr, ssim, psnrHvsM, mse, holes;
};

// Throws epivol::Error when counts or sizes differ.
QualityReport evaluate(const std::vector<Image8>& test, const std::vector<Image8>& reference);

nlohmann::json statsJson(const std::vector<double>& v);  // {median, min, max}
// `quality` object of the report: each metric {mean, min, max} and per_view[]. Infinite PSNR
// (identical views) is written as null: JSON has no infinity; mse 0 says why.
nlohmann::json qualityJson(const QualityReport& report);

}  // namespace epivol::bench
