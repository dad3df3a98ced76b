#pragma once
// Minimal SVG line/scatter charts for the benchmark report: no plotting library on Debian fits
// a C++ tool, and the report must open in any browser.
#include <string>
#include <utility>
#include <vector>

namespace epivol::bench {

struct Series {
  std::string name;
  std::vector<std::pair<double, double>> points;  // (x, y)
  bool lines = true;                              // false: markers only (scatter)
};

struct Chart {
  std::string title, xLabel, yLabel;
  std::vector<Series> series;
  bool logX = false, logY = false;
};

// One chart as an SVG <g> of width x height at (x, y).
std::string renderChart(const Chart& chart, double x, double y, double width, double height);
// Charts laid out in a grid of `cols` columns, each 520 x 340, as a whole SVG document.
std::string renderReport(const std::string& title, const std::vector<Chart>& charts, int cols = 2);

}  // namespace epivol::bench
