#pragma once
// Time per stage: one mark at the start of the frame and one at the end of each stage, so stages
// need not nest and their sum is the frame's time. Stages with the same name accumulate.
// Two clocks: GL_TIMESTAMP queries (a GPU's own clock, no stall), or the wall clock after
// glFinish at every mark, for renderers whose timestamps do not see the work (llvmpipe defers
// rasterization past the query: its timestamps read near zero for a whole volume's fill).
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "gl/Objects.h"

namespace epivol::gl {

class StageTimer {
 public:
  enum class Clock { GpuTimestamps, WallAfterFinish };
  void setClock(Clock c) { clock_ = c; }
  Clock clock() const { return clock_; }
  void begin();                       // first timestamp of the frame
  void mark(const std::string& stage);  // ends `stage` here
  // Runs after every mark (with the wall clock, once the stage's work is done): a caller may
  // wait there (Renderer::setBetweenStages). The wall clock leaves that wait out of the stages.
  void setAfterMark(std::function<void()> hook) { afterMark_ = std::move(hook); }
  // Waits for the queries; returns (stage, ms) in first-seen order and the total.
  std::vector<std::pair<std::string, double>> resolve(double& totalMs);

 private:
  Query& next();
  std::vector<Query> pool_;
  std::vector<std::string> names_;  // names_[k] ends at query k + 1
  std::vector<double> wallMs_;      // WallAfterFinish: the marks' times
  size_t used_ = 0;
  Clock clock_ = Clock::GpuTimestamps;
  std::function<void()> afterMark_;
  double pausedMs_ = 0;  // in afterMark_ since begin()
};

}  // namespace epivol::gl
