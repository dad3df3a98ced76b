#include "Farm.h"

#include <sys/stat.h>
#include <unistd.h>

#include <sstream>

#include "CliOptions.h"
#include "Sequence.h"
#include "epivol/Error.h"
#include "epivol/ImageIO.h"
#include "epivol/Quilt.h"
#include "epivol/Scene.h"

namespace fs = std::filesystem;

namespace epivol::farm {
namespace {

// The value of `--flag V` or `--flag=V` among the render arguments (the last one wins, as in
// CLI11); nullopt when absent, "" when given without a value.
std::optional<std::string> argValue(const std::vector<std::string>& args, const std::string& flag) {
  std::optional<std::string> value;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == flag) {
      value = (i + 1 < args.size() && !args[i + 1].starts_with("--")) ? args[i + 1] : "";
    } else if (args[i].starts_with(flag + "=")) {
      value = args[i].substr(flag.size() + 1);
    }
  }
  return value;
}

int intArg(const std::vector<std::string>& args, const std::string& flag, int fallback) {
  const auto v = argValue(args, flag);
  if (!v) return fallback;
  try {
    std::size_t used = 0;
    const int i = std::stoi(*v, &used);
    if (used == v->size()) return i;
  } catch (const std::exception&) {
  }
  throw Error(flag + ": '" + *v + "' is not an integer");
}

double doubleArg(const std::vector<std::string>& args, const std::string& flag, double fallback) {
  const auto v = argValue(args, flag);
  if (!v) return fallback;
  try {
    std::size_t used = 0;
    const double d = std::stod(*v, &used);
    if (used == v->size()) return d;
  } catch (const std::exception&) {
  }
  throw Error(flag + ": '" + *v + "' is not a number");
}

// The arguments without `--flag V` / `--flag=V`.
std::vector<std::string> withoutArg(const std::vector<std::string>& args, const std::string& flag) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == flag) {
      if (i + 1 < args.size() && !args[i + 1].starts_with("--")) ++i;
      continue;
    }
    if (args[i].starts_with(flag + "=")) continue;
    out.push_back(args[i]);
  }
  return out;
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string quoteAll(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += " " + quote(a);
  return s;
}

fs::path absolute(const std::string& p) { return fs::absolute(p).lexically_normal(); }

void writeScript(const fs::path& path, const std::string& text) {
  writeFileAtomic(path, text);
  ::chmod(path.c_str(), 0755);
}

std::string header(const SlurmArgs& a, const std::string& name, const fs::path& logs,
                   const std::string& logName, bool gpu) {
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by `epivol farm slurm`; submit with submit.sh.\n"
    << "#SBATCH --job-name=" << name << "\n"
    << "#SBATCH --output=" << (logs / logName).string() << "\n"
    << "#SBATCH --open-mode=append\n"
    << "#SBATCH --chdir=" << fs::current_path().string() << "\n";
  if (!a.partition.empty()) s << "#SBATCH --partition=" << a.partition << "\n";
  if (!a.account.empty()) s << "#SBATCH --account=" << a.account << "\n";
  if (!a.time.empty()) s << "#SBATCH --time=" << a.time << "\n";
  if (!a.mem.empty()) s << "#SBATCH --mem=" << a.mem << "\n";
  if (gpu && a.gpus > 0) s << "#SBATCH --gres=gpu:" << a.gpus << "\n";
  if (gpu && a.cpusPerTask > 0) s << "#SBATCH --cpus-per-task=" << a.cpusPerTask << "\n";
  return s.str();
}

}  // namespace

std::vector<std::pair<int, int>> splitRange(int first, int last, int tasks) {
  const int n = last - first + 1;
  tasks = std::max(1, std::min(tasks, n));
  std::vector<std::pair<int, int>> out;
  int at = first;
  for (int t = 0; t < tasks; ++t) {
    const int size = n / tasks + (t < n % tasks ? 1 : 0);
    out.emplace_back(at, at + size - 1);
    at += size;
  }
  return out;
}

std::vector<std::string> writeSlurmJob(const SlurmArgs& a) {
  if (a.out.empty()) throw Error("farm slurm: --out DIR (the job folder) is required");
  if (a.tasks < 1 || a.tasks > 100000) throw Error("--tasks: must be in 1..100000");
  if (a.split != "frames" && a.split != "views")
    throw Error("--split: expected frames or views, got '" + a.split + "'");
  if (a.gpus < 0) throw Error("--gpus: must not be negative");
  for (const char* own : {"--frame-range", "--view-range", "--resume"})
    if (argValue(a.renderArgs, own))
      throw Error(std::string("farm slurm: leave ") + own + " out of the render arguments: the job sets it per task");
  const auto& r = a.renderArgs;
  const auto quilt = argValue(r, "--quilt");
  const auto viewsOut = argValue(r, "--views-out");
  if (!quilt && !viewsOut)
    throw Error("farm slurm: the render arguments need --quilt FILE or --views-out DIR (where the tasks write)");

  const int views = intArg(r, "--views", 48);
  if (views < 1) throw Error("--views: must be at least 1 (got " + std::to_string(views) + ")");
  const glm::ivec2 size = cli::parseSize("--size", argValue(r, "--size").value_or("420x560"));
  const auto gridText = argValue(r, "--quilt-grid");
  const QuiltGrid grid = gridText ? cli::parseGrid("--quilt-grid", *gridText) : defaultQuiltGrid(views);
  const QuiltLayout layout = makeQuiltLayout(views, size.x, size.y, grid);

  // The frames, when the render is a sequence (the same rule `epivol render` applies).
  std::optional<seq::Range> frames;
  const auto sequence = argValue(r, "--sequence");
  const auto animation = argValue(r, "--animation");
  if (sequence || animation) {
    std::optional<seq::CameraPath> path;
    if (sequence) path = seq::loadCameraPath(*sequence);
    std::optional<SceneData> scene;
    const Animation* anim = nullptr;
    if (animation) {
      scene = loadSceneSpec(argValue(r, "--scene").value_or("builtin:atrium"), intArg(r, "--detail", 1));
      anim = &findAnimation(*scene, *animation);
    }
    frames = seq::sequenceFrames(path, anim, doubleArg(r, "--fps", 30));
  }

  const fs::path dir = absolute(a.out);
  const fs::path logs = dir / "logs";
  fs::create_directories(logs);
  const std::string epivol = a.epivol.empty() ? fs::read_symlink("/proc/self/exe").string() : a.epivol;

  std::vector<std::pair<int, int>> chunks;
  std::vector<std::string> taskArgs = r;
  std::string collect;
  if (a.split == "frames") {
    if (!frames) throw Error("--split frames needs a sequence (--sequence or --animation in the render arguments)");
    chunks = splitRange(frames->first, frames->last, a.tasks);
    // The collect job checks every output of every frame; it needs no GPU.
    std::ostringstream expected;
    for (int f = frames->first; f <= frames->last; ++f) {
      if (quilt) expected << absolute(seq::numberedQuiltPath(*quilt, f, layout).string()).string() << "\n";
      if (viewsOut)
        for (int v = 0; v < views; ++v) expected << absolute(seq::viewPath(*viewsOut, f, v).string()).string() << "\n";
    }
    writeFileAtomic(dir / "expected.txt", expected.str());
    collect = "missing=0\nwhile IFS= read -r f; do\n  [ -s \"$f\" ] || { echo \"missing: $f\"; missing=$((missing + 1)); }\n"
              "done < " + quote((dir / "expected.txt").string()) +
              "\nif [ \"$missing\" -ne 0 ]; then echo \"$missing outputs missing\"; exit 1; fi\n"
              "echo \"all $(wc -l < " + quote((dir / "expected.txt").string()) + ") outputs present\"\n";
  } else {
    if (!quilt) throw Error("--split views assembles a quilt: give --quilt FILE in the render arguments");
    if (viewsOut) throw Error("--split views writes the views itself: leave --views-out out of the render arguments");
    if (fs::path(*quilt).extension() != ".png")
      throw Error("--split views: the quilt must be .png (the views travel as 8-bit PNG, so an .exr "
                  "quilt would lose precision); use --split frames for EXR");
    chunks = splitRange(0, views - 1, a.tasks);
    const fs::path parts = dir / "views";
    taskArgs = withoutArg(taskArgs, "--quilt");
    taskArgs.push_back("--views-out");
    taskArgs.push_back(parts.string());
    std::string assemble = quote(epivol) + " assemble %DIR% --views " + std::to_string(views) +
                           " --quilt " + quote(absolute(*quilt).string());
    if (gridText) assemble += " --quilt-grid " + quote(*gridText);
    if (!frames) {
      collect = "exec " + std::string(assemble).replace(assemble.find("%DIR%"), 5, quote(parts.string())) + "\n";
    } else {
      std::string perFrame = assemble;
      perFrame.replace(perFrame.find("%DIR%"), 5, quote(parts.string()) + "/\"$tag\"");
      collect = "for f in $(seq " + std::to_string(frames->first) + " " + std::to_string(frames->last) +
                "); do\n  tag=$(printf %04d \"$f\")\n  " + perFrame + " --frame \"$f\"\ndone\n";
    }
  }

  std::ostringstream render;
  render << header(a, a.name, logs, "render_%A_%a.out", true) << "#SBATCH --array=0-"
         << chunks.size() - 1 << "\n"
         << "#SBATCH --requeue\n"
         << "# Each task renders one " << (a.split == "frames" ? "frame" : "view")
         << " range; --resume makes a requeued or re-run task skip what is already written.\n"
         << "set -euo pipefail\nranges=(";
  for (const auto& [f, l] : chunks) render << " " << f << ":" << l;
  render << " )\nrange=${ranges[$SLURM_ARRAY_TASK_ID]}\n"
         << "echo \"task $SLURM_ARRAY_TASK_ID on $(hostname): " << a.split
         << " $range (restart ${SLURM_RESTART_COUNT:-0})\"\n"
         << "exec " << quote(epivol) << " render" << quoteAll(taskArgs)
         << (a.split == "frames" ? " --frame-range" : " --view-range") << " \"$range\" --resume\n";
  writeScript(dir / "render.sbatch", render.str());

  std::ostringstream assemble;
  assemble << header(a, a.name + "-collect", logs, "collect_%j.out", false) << "set -euo pipefail\n"
           << collect;
  writeScript(dir / "assemble.sbatch", assemble.str());

  const std::string rs = quote((dir / "render.sbatch").string());
  const std::string as = quote((dir / "assemble.sbatch").string());
  std::vector<std::string> lines = {
      "jid=$(sbatch --parsable " + rs + ")",
      "sbatch --parsable --dependency=afterok:${jid%%;*} " + as,
  };
  std::string submit = "#!/bin/bash\n# Submits the render array, then the collect job once every task succeeded.\nset -euo pipefail\n";
  for (const auto& l : lines) submit += l + "\n";
  writeScript(dir / "submit.sh", submit);
  return lines;
}

}  // namespace epivol::farm
