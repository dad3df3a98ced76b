#pragma once
// GPU time per stage from GL_TIMESTAMP queries: one timestamp at the start of the frame and one
// at the end of each stage, so stages need not nest and their sum is the frame's GPU time.
// Stages with the same name (e.g. one per view) accumulate.
#include <string>
#include <utility>
#include <vector>

#include "gl/Objects.h"

namespace epivol::gl {

class StageTimer {
 public:
  void begin();                       // first timestamp of the frame
  void mark(const std::string& stage);  // ends `stage` here
  // Waits for the queries; returns (stage, ms) in first-seen order and the total.
  std::vector<std::pair<std::string, double>> resolve(double& totalMs);

 private:
  Query& next();
  std::vector<Query> pool_;
  std::vector<std::string> names_;  // names_[k] ends at query k + 1
  size_t used_ = 0;
};

}  // namespace epivol::gl
