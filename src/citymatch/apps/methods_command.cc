// citymatch methods
#include <cstdio>

#include "citymatch/apps/commands.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

// Why a method cannot run, or which weight files it would load.
std::string MethodNote(const MethodInfo& m) {
  if (!m.available) return " (" + m.missing_reason + ")";
  std::string note;
  for (const std::string& name : m.weights) {
    const WeightStatus w = CheckWeights(name);
    note += " [weights " + w.path + ": " +
            (w.reconstruction ? "a reconstruction, not the official file" : w.state) + "]";
  }
  return note;
}

int RunMethods() {
  std::printf("%-20s %-9s %s\n", "method", "status", "description");
  for (const MethodInfo& m : ListMethods()) {
    std::printf("%-20s %-9s %s%s\n", m.name.c_str(), m.available ? "runnable" : "unusable",
                m.description.c_str(), MethodNote(m).c_str());
    std::printf("%-20s %-9s reference: %s\n", "", "", m.reference.c_str());
    if (!m.settings.empty()) {
      std::string keys;
      for (const std::string& kv : m.settings) keys += (keys.empty() ? "" : ", ") + kv;
      std::printf("%-20s %-9s --set %s\n", "", "", keys.c_str());
    }
  }
  return 0;
}

}  // namespace

void AddMethodsCommand(CLI::App* app, CommandList* commands) {
  CLI::App* cmd = app->add_subcommand("methods", "list every method and whether it can run here");
  commands->push_back({cmd, RunMethods});
}

}  // namespace citymatch
