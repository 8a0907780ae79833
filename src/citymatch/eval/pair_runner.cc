#include "citymatch/eval/pair_runner.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>

#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/timer.h"

namespace citymatch {

std::vector<nlohmann::json> RunPairs(int n, const std::function<nlohmann::json(int)>& evaluate,
                                     const PairRunnerOptions& options, PairRunStats* stats) {
  std::vector<nlohmann::json> records(std::max(n, 0));
  std::vector<char> done(records.size(), 0);
  std::string record_dir;
  if (!options.out_dir.empty()) {
    record_dir = JoinPath(JoinPath(options.out_dir, "records"), HashHex(options.config));
    CreateDirectories(record_dir);
    WriteFileAtomic(JoinPath(record_dir, "config.txt"), options.config + "\n");
  }
  auto record_path = [&](int i) { return JoinPath(record_dir, std::to_string(i) + ".json"); };
  auto input_key = [&](int i) { return options.input_key ? options.input_key(i) : std::string(); };

  std::vector<char> wanted(records.size(), 1);
  int num_wanted = std::max(n, 0);
  if (options.include) {
    num_wanted = 0;
    for (int i = 0; i < n; ++i) num_wanted += (wanted[i] = options.include(i) ? 1 : 0);
  }
  int reused = 0;
  if (!record_dir.empty() && !options.overwrite) {
    for (int i = 0; i < n; ++i) {
      if (!wanted[i]) continue;
      const std::string path = record_path(i);
      if (!FileExists(path)) continue;
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(ReadFile(path));
      } catch (const std::exception&) {
        LogWarning(path + ": unreadable stored record, recomputing it");
        continue;
      }
      // Outside the try: a missing input is the run's error, not the record's.
      if (j.is_object() && j.contains("record") && j["_config"] == options.config &&
          j["_inputs"] == input_key(i)) {
        records[i] = std::move(j["record"]);
        done[i] = 1;
        ++reused;
      }
    }
  }
  if (reused > 0) {
    LogInfo(options.label + ": resuming, " + std::to_string(reused) + " of " +
            std::to_string(num_wanted) + " pairs already evaluated");
  }

  int jobs =
      options.jobs > 0 ? options.jobs : static_cast<int>(std::thread::hardware_concurrency());
  jobs = std::max(1, std::min(jobs, num_wanted - reused));

  std::mutex mutex;
  Timer wall;
  int evaluated = 0;
  std::atomic<int> next{0};
  std::atomic<bool> stop{false};
  std::exception_ptr first_error;
  int completed = reused;
  Progress progress(options.label, num_wanted);
  if (options.progress) progress.Update(completed);

  auto worker = [&]() {
    while (!stop) {
      const int i = next++;
      if (i >= n) return;
      if (done[i] || !wanted[i]) continue;
      try {
        // The key before the evaluation: a file edited meanwhile is not
        // stored under its new content.
        const std::string key = record_dir.empty() ? std::string() : input_key(i);
        nlohmann::json rec = evaluate(i);
        if (!record_dir.empty()) {
          nlohmann::json stored;
          stored["_config"] = options.config;
          stored["_inputs"] = key;
          stored["record"] = rec;
          WriteFileAtomic(record_path(i), stored.dump() + "\n");
        }
        std::lock_guard<std::mutex> lock(mutex);
        records[i] = std::move(rec);
        ++completed;
        ++evaluated;
        if (options.progress) progress.Update(completed);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!first_error) first_error = std::current_exception();
        stop = true;
      }
    }
  };
  if (jobs <= 1) {
    worker();
  } else {
    std::vector<std::thread> threads;
    for (int t = 0; t < jobs; ++t) threads.emplace_back(worker);
    for (std::thread& t : threads) t.join();
  }
  progress.Finish();
  if (stats) {
    stats->evaluated = evaluated;
    stats->resumed = reused;
    stats->jobs = num_wanted - reused > 0 ? jobs : 0;
    stats->wall_s = wall.ElapsedSeconds();
  }
  if (first_error) std::rethrow_exception(first_error);
  return records;
}

}  // namespace citymatch
