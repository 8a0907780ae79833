// citymatch weights list | verify | fetch
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/nn/weights.h"

namespace citymatch {

void AddWeightsCommands(CLI::App* app, CommandList* commands) {
  CLI::App* weights =
      app->add_subcommand("weights", "pretrained weight files: list, verify, fetch");
  weights->require_subcommand(1);
  CLI::App* list =
      weights->add_subcommand("list", "every model: present / missing / checksum, and where");
  CLI::App* verify =
      weights->add_subcommand("verify", "check the checksums of every present weight file");
  CLI::App* fetch = weights->add_subcommand(
      "fetch", "download a model's official file (needs a network), verify it, store it");
  auto name = std::make_shared<std::string>();
  fetch->add_option("name", *name, "model name (see `citymatch weights list`)")->required();

  commands->push_back({list, [] {
                         std::cout << WeightsListTable();
                         return 0;
                       }});
  commands->push_back({verify, [] {
                         std::string report;
                         const int rc = WeightsVerify(&report);
                         std::cout << report;
                         return rc;
                       }});
  commands->push_back({fetch, [name] {
                         WeightsFetch(*name);
                         std::cout << "stored " << ResolveWeights(*name) << "\n";
                         return 0;
                       }});
}

}  // namespace citymatch
