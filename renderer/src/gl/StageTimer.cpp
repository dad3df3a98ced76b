#include "gl/StageTimer.h"

#include <algorithm>

namespace epivol::gl {

Query& StageTimer::next() {
  if (used_ == pool_.size()) pool_.emplace_back();
  return pool_[used_++];
}

void StageTimer::begin() {
  used_ = 0;
  names_.clear();
  glQueryCounter(next().id(), GL_TIMESTAMP);
}

void StageTimer::mark(const std::string& stage) {
  names_.push_back(stage);
  glQueryCounter(next().id(), GL_TIMESTAMP);
}

std::vector<std::pair<std::string, double>> StageTimer::resolve(double& totalMs) {
  std::vector<GLuint64> t(used_, 0);
  for (size_t i = 0; i < used_; ++i) glGetQueryObjectui64v(pool_[i].id(), GL_QUERY_RESULT, &t[i]);
  std::vector<std::pair<std::string, double>> out;
  for (size_t k = 0; k < names_.size(); ++k) {
    const double ms = static_cast<double>(t[k + 1] - t[k]) * 1e-6;
    auto it = std::find_if(out.begin(), out.end(), [&](auto& p) { return p.first == names_[k]; });
    if (it == out.end())
      out.emplace_back(names_[k], ms);
    else
      it->second += ms;
  }
  totalMs = used_ > 1 ? static_cast<double>(t[used_ - 1] - t[0]) * 1e-6 : 0.0;
  return out;
}

}  // namespace epivol::gl
