#include "Svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace epivol::bench {
namespace {

const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
                          "#e377c2", "#17becf"};

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

}  // namespace

std::string renderChart(const Chart& c, double x0, double y0, double w, double h) {
  const double left = 62, right = 130, top = 28, bottom = 42;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
  auto tx = [&](double v) { return c.logX ? std::log10(std::max(v, 1e-9)) : v; };
  auto ty = [&](double v) { return c.logY ? std::log10(std::max(v, 1e-9)) : v; };
  for (const auto& s : c.series)
    for (auto [px, py] : s.points) {
      if (!std::isfinite(px) || !std::isfinite(py)) continue;
      xmin = std::min(xmin, tx(px));
      xmax = std::max(xmax, tx(px));
      ymin = std::min(ymin, ty(py));
      ymax = std::max(ymax, ty(py));
    }
  if (!std::isfinite(xmin)) xmin = 0, xmax = 1, ymin = 0, ymax = 1;
  if (xmax - xmin < 1e-12) xmax = xmin + 1;
  if (ymax - ymin < 1e-12) ymax = ymin + 1;
  const double padY = 0.05 * (ymax - ymin);
  ymin -= padY;
  ymax += padY;
  const double pw = w - left - right, ph = h - top - bottom;
  auto X = [&](double v) { return x0 + left + (tx(v) - xmin) / (xmax - xmin) * pw; };
  auto Y = [&](double v) { return y0 + top + ph - (ty(v) - ymin) / (ymax - ymin) * ph; };
  std::string o = "<g font-family=\"sans-serif\" font-size=\"11\">\n";
  o += "<text x=\"" + num(x0 + w / 2) + "\" y=\"" + num(y0 + 16) +
       "\" text-anchor=\"middle\" font-size=\"13\">" + esc(c.title) + "</text>\n";
  o += "<rect x=\"" + num(x0 + left) + "\" y=\"" + num(y0 + top) + "\" width=\"" + num(pw) +
       "\" height=\"" + num(ph) + "\" fill=\"none\" stroke=\"#888\"/>\n";
  for (int i = 0; i <= 4; ++i) {
    const double fx = xmin + (xmax - xmin) * i / 4, fy = ymin + (ymax - ymin) * i / 4;
    const double vx = c.logX ? std::pow(10, fx) : fx, vy = c.logY ? std::pow(10, fy) : fy;
    o += "<text x=\"" + num(X(vx)) + "\" y=\"" + num(y0 + top + ph + 14) +
         "\" text-anchor=\"middle\">" + num(vx) + "</text>\n";
    o += "<text x=\"" + num(x0 + left - 4) + "\" y=\"" + num(Y(vy) + 4) +
         "\" text-anchor=\"end\">" + num(vy) + "</text>\n";
  }
  o += "<text x=\"" + num(x0 + left + pw / 2) + "\" y=\"" + num(y0 + h - 8) +
       "\" text-anchor=\"middle\">" + esc(c.xLabel) + "</text>\n";
  o += "<text transform=\"translate(" + num(x0 + 14) + "," + num(y0 + top + ph / 2) +
       ") rotate(-90)\" text-anchor=\"middle\">" + esc(c.yLabel) + "</text>\n";
  for (size_t i = 0; i < c.series.size(); ++i) {
    const auto& s = c.series[i];
    const std::string col = kColours[i % 8];
    std::string pts;
    for (auto [px, py] : s.points)
      if (std::isfinite(px) && std::isfinite(py)) pts += num(X(px)) + "," + num(Y(py)) + " ";
    if (s.lines && !pts.empty())
      o += "<polyline fill=\"none\" stroke=\"" + col + "\" stroke-width=\"1.5\" points=\"" + pts + "\"/>\n";
    for (auto [px, py] : s.points)
      if (std::isfinite(px) && std::isfinite(py))
        o += "<circle cx=\"" + num(X(px)) + "\" cy=\"" + num(Y(py)) + "\" r=\"2.5\" fill=\"" + col + "\"/>\n";
    const double ly = y0 + top + 10 + 14 * static_cast<double>(i);
    o += "<rect x=\"" + num(x0 + w - right + 8) + "\" y=\"" + num(ly - 8) +
         "\" width=\"10\" height=\"10\" fill=\"" + col + "\"/>\n";
    o += "<text x=\"" + num(x0 + w - right + 22) + "\" y=\"" + num(ly + 1) + "\">" + esc(s.name) + "</text>\n";
  }
  return o + "</g>\n";
}

std::string renderReport(const std::string& title, const std::vector<Chart>& charts, int cols) {
  const double cw = 520, ch = 340;
  const int rows = static_cast<int>((charts.size() + cols - 1) / cols);
  std::string o = "<?xml version=\"1.0\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                  num(cw * cols) + "\" height=\"" + num(ch * rows + 30) + "\">\n";
  o += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o += "<text x=\"10\" y=\"20\" font-family=\"sans-serif\" font-size=\"15\">" + esc(title) + "</text>\n";
  for (size_t i = 0; i < charts.size(); ++i)
    o += renderChart(charts[i], cw * (i % cols), 30 + ch * (i / cols), cw, ch);
  return o + "</svg>\n";
}

}  // namespace epivol::bench
