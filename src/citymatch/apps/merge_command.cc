// citymatch merge OUT SHARD_DIR...: the shards of an eval (--shard K/N) into
// the result one process would have written.
#include <iostream>
#include <memory>

#include "citymatch/apps/cli.h"
#include "citymatch/apps/commands.h"
#include "citymatch/eval/shard_merge.h"

namespace citymatch {

void AddMergeCommand(CLI::App* app, CommandList* commands) {
  struct State {
    std::string out;
    std::vector<std::string> shards;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app->add_subcommand(
      "merge", "join the shards of an eval (--shard K/N) into one result folder");
  cmd->add_option("out", s->out, "the result folder (summary.json, pairs.jsonl, plots)")
      ->required();
  cmd->add_option("shards", s->shards, "the shards' --out folders, all N of them")
      ->required()
      ->expected(1, -1);
  commands->push_back({cmd, [s] {
                         std::vector<std::string> args = PrepareShardMerge(s->out, s->shards);
                         args.push_back("--out");
                         args.push_back(s->out);
                         std::cerr << "merge: " << s->shards.size()
                                   << " shards; running the eval on their records:";
                         for (const std::string& a : args) std::cerr << " " << a;
                         std::cerr << "\n";
                         std::vector<char*> argv;
                         std::string program = "citymatch";
                         argv.push_back(program.data());
                         for (std::string& a : args) argv.push_back(a.data());
                         return RunCli(static_cast<int>(argv.size()), argv.data());
                       }});
}

}  // namespace citymatch
