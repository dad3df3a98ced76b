#pragma once
// `epivol farm slurm`: writes a Slurm job for a render: a job array whose tasks each render a
// frame range or a view range with --resume (so a requeued task redoes only what is missing),
// and a collect job to run after every task succeeded (--dependency=afterok) that assembles
// view ranges into quilts or checks that every frame is there. No sockets, no GL: it only reads
// the render arguments it passes through.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace epivol::farm {

struct SlurmArgs {
  std::string out;            // job folder: render.sbatch, assemble.sbatch, submit.sh, logs/
  int tasks = 4;
  std::string split = "frames";  // frames | views
  int gpus = 0;               // > 0: --gres=gpu:N per task
  std::string partition, time, account;
  int cpusPerTask = 0;        // 0: the cluster default
  std::string mem;            // e.g. 16G
  std::string epivol;         // binary the tasks run (default: this one)
  std::string name = "epivol";
  std::vector<std::string> renderArgs;  // passed to `epivol render` unchanged
};

// The inclusive chunks of first..last split into at most `tasks` contiguous ranges of sizes
// that differ by at most one.
std::vector<std::pair<int, int>> splitRange(int first, int last, int tasks);

// Writes the scripts and returns the lines to submit them. Throws epivol::Error for render
// arguments that cannot be split (no --quilt for a view split, a frame split of one frame,
// --frame-range/--view-range/--resume given, which the job adds itself).
std::vector<std::string> writeSlurmJob(const SlurmArgs& args);

}  // namespace epivol::farm
