#pragma once
// `epivol bench`: the speed-versus-error sweep of thesis chapter 4. Pipelines are interleaved
// (A B A B) inside one process so that drift in the machine hits all of them alike; every speed
// figure is a median after warm-up and is written next to its error against the reference.
#include <string>
#include <vector>

namespace epivol::bench {

struct BenchArgs {
  std::vector<std::string> scenes{"builtin:atrium@1", "builtin:atrium@2"};  // spec[@detail]
  std::vector<std::string> pipelines{"deferred", "multiview", "center", "dual"};
  std::vector<int> views{2, 10, 25, 50, 75, 100};
  std::vector<std::string> sizes{"256x256"};
  std::string reference = "deferred";
  std::string acquisition = "auto";  // epipolar source acquisition: auto, peel or single-pass
  std::string visibility = "off";    // epipolar conservative visibility estimation: on or off
  std::string sharedScenes = "../shared/scenes";  // real scenes are added when this exists
  bool realScenes = true;
  int frames = 3;   // timed frames per round, after one warm-up
  int rounds = 2;   // interleaved rounds
  std::string out = "out/bench";
  bool quiet = false;
};

// Runs the sweep and writes out/results.csv, out/results.json and out/report.svg. Returns 0.
int runBench(const BenchArgs& args);

}  // namespace epivol::bench
