#include "citymatch/eval/demo.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/eval/output_paths.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/matching/method.h"

namespace citymatch {
namespace {

std::vector<MethodInfo> SelectMethods(const std::vector<std::string>& names) {
  const std::vector<MethodInfo> all = ListMethods();
  if (names.empty()) return all;
  std::vector<MethodInfo> selected;
  for (const std::string& name : names) {
    const auto it =
        std::find_if(all.begin(), all.end(), [&](const MethodInfo& m) { return m.name == name; });
    if (it == all.end()) ThrowError("demo: unknown method '" + name + "'");
    selected.push_back(*it);
  }
  return selected;
}

std::string DemoRoot(const std::string& out_dir) {
  if (!out_dir.empty()) {
    CreateDirectories(out_dir);
    return out_dir;
  }
  char tmpl[] = "/tmp/citymatch-demo-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) ThrowError("demo: cannot create a temporary folder in /tmp");
  return tmpl;
}

}  // namespace

DemoResult RunDemo(const DemoOptions& options) {
  Timer timer;
  // Before anything is written, so a bad name leaves no folder behind.
  const std::vector<MethodInfo> methods = SelectMethods(options.methods);
  DemoResult r;
  r.root = DemoRoot(options.out_dir);
  const bool temporary = options.out_dir.empty();
  r.data_dir = JoinPath(r.root, "data");
  if (options.on_generate) options.on_generate(r.data_dir);
  SynthProceduralOptions so = options.scene;
  so.out_dir = r.data_dir;
  so.seed = options.seed;
  r.scene = SynthesizeProcedural(so);
  if (options.on_generated) options.on_generated(r.scene);

  for (const MethodInfo& m : methods) {
    if (!m.available) {
      r.not_run.push_back(m.name + ": " + m.missing_reason);
      continue;
    }
    TumEvalOptions o;
    o.data_dir = r.data_dir;
    o.method = m.name;
    o.max_pairs = options.max_pairs;
    o.progress = options.progress;
    o.out_dir = JoinPath(r.root, DefaultResultDir(Benchmark::kTum, m.name));
    if (options.on_evaluate) options.on_evaluate(m.name);
    r.summaries.push_back(RunTumEval(o).summary);
  }
  r.seconds = timer.ElapsedSeconds();
  if (temporary && !options.keep) {
    std::error_code ec;
    std::filesystem::remove_all(r.root, ec);
    r.removed = true;
  }
  return r;
}

}  // namespace citymatch
