#include "Evaluation.h"

#include <algorithm>
#include <cmath>

#include "epivol/Error.h"
#include "epivol/ImageIO.h"

namespace epivol::bench {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void TimedRun::add(const FrameStats& f) {
  cpuMs.push_back(f.cpuMs);
  gpuMs.push_back(f.gpuMs);
  for (const auto& [name, ms] : f.stagesMs) stagesMs[name].push_back(ms);
  last = f;
}

void timeFrames(Renderer& renderer, Renderer::SceneId scene, const CameraRail& rail,
                const RenderOptions& options, int frames, TimedRun& run) {
  renderer.renderFrame(scene, rail, options);
  for (int f = 0; f < frames; ++f) run.add(renderer.renderFrame(scene, rail, options));
}

std::vector<Image8> readViews8(Renderer& renderer, int views) {
  std::vector<Image8> out;
  out.reserve(static_cast<size_t>(views));
  for (int v = 0; v < views; ++v) out.push_back(toSrgb8(renderer.readView(v)));
  return out;
}

QualityReport evaluate(const std::vector<Image8>& test, const std::vector<Image8>& reference) {
  if (test.size() != reference.size())
    throw Error("evaluate: " + std::to_string(test.size()) + " views against " +
                std::to_string(reference.size()) + " reference views");
  QualityReport r;
  std::vector<double> psnr, ssim, hvsm, mse, holes;
  for (size_t v = 0; v < test.size(); ++v) {
    ViewQuality vq;
    vq.q = compareImages(test[v], reference[v]);
    size_t covered = 0, missing = 0;
    for (size_t i = 3; i < reference[v].rgba.size(); i += 4)
      if (reference[v].rgba[i] > 127) {
        ++covered;
        missing += test[v].rgba[i] <= 127;
      }
    vq.holeFraction = covered ? static_cast<double>(missing) / covered : 0.0;
    psnr.push_back(vq.q.psnr_db);
    ssim.push_back(vq.q.ssim);
    hvsm.push_back(vq.q.psnr_hvs_m_db);
    mse.push_back(vq.q.mse);
    holes.push_back(vq.holeFraction);
    r.perView.push_back(vq);
  }
  r.psnr = aggregate(psnr);
  r.ssim = aggregate(ssim);
  r.psnrHvsM = aggregate(hvsm);
  r.mse = aggregate(mse);
  r.holes = aggregate(holes);
  return r;
}

nlohmann::json statsJson(const std::vector<double>& v) {
  return {{"median", median(v)},
          {"min", v.empty() ? 0 : *std::min_element(v.begin(), v.end())},
          {"max", v.empty() ? 0 : *std::max_element(v.begin(), v.end())}};
}

namespace {
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
nlohmann::json agg(const Aggregate& a) {
  return {{"mean", number(a.mean)}, {"min", number(a.min)}, {"max", number(a.max)}};
}
}  // namespace

nlohmann::json qualityJson(const QualityReport& r) {
  nlohmann::json q;
  q["psnr_db"] = agg(r.psnr);
  q["ssim"] = agg(r.ssim);
  q["psnr_hvs_m_db"] = agg(r.psnrHvsM);
  q["mse"] = agg(r.mse);
  q["hole_fraction"] = agg(r.holes);
  nlohmann::json per = nlohmann::json::array();
  for (size_t v = 0; v < r.perView.size(); ++v) {
    const auto& x = r.perView[v];
    per.push_back({{"view", v},
                   {"psnr_db", number(x.q.psnr_db)},
                   {"ssim", x.q.ssim},
                   {"psnr_hvs_m_db", number(x.q.psnr_hvs_m_db)},
                   {"mse", x.q.mse},
                   {"hole_fraction", x.holeFraction}});
  }
  q["per_view"] = per;
  return q;
}

}  // namespace epivol::bench
