#include "gl/StageTimer.h"

#include <algorithm>
#include <chrono>

namespace epivol::gl {

Query& StageTimer::next() {
  if (used_ == pool_.size()) pool_.emplace_back();
  return pool_[used_++];
}

namespace {
double nowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

void StageTimer::begin() {
  used_ = 0;
  pausedMs_ = 0;
  names_.clear();
  wallMs_.clear();
  if (clock_ == Clock::WallAfterFinish) {
    glFinish();
    wallMs_.push_back(nowMs());
  } else {
    glQueryCounter(next().id(), GL_TIMESTAMP);
  }
}

void StageTimer::mark(const std::string& stage) {
  names_.push_back(stage);
  if (clock_ == Clock::WallAfterFinish) {
    glFinish();
    wallMs_.push_back(nowMs() - pausedMs_);
  } else {
    glQueryCounter(next().id(), GL_TIMESTAMP);
  }
  if (afterMark_) {
    const double start = nowMs();
    afterMark_();
    pausedMs_ += nowMs() - start;
  }
}

std::vector<std::pair<std::string, double>> StageTimer::resolve(double& totalMs) {
  std::vector<double> t;
  if (clock_ == Clock::WallAfterFinish) {
    t = wallMs_;
  } else {
    for (size_t i = 0; i < used_; ++i) {
      GLuint64 v = 0;
      glGetQueryObjectui64v(pool_[i].id(), GL_QUERY_RESULT, &v);
      t.push_back(static_cast<double>(v) * 1e-6);
    }
  }
  std::vector<std::pair<std::string, double>> out;
  for (size_t k = 0; k < names_.size() && k + 1 < t.size(); ++k) {
    const double ms = t[k + 1] - t[k];
    auto it = std::find_if(out.begin(), out.end(), [&](auto& p) { return p.first == names_[k]; });
    if (it == out.end())
      out.emplace_back(names_[k], ms);
    else
      it->second += ms;
  }
  totalMs = t.size() > 1 ? t.back() - t.front() : 0.0;
  return out;
}

}  // namespace epivol::gl
