// One example per command, shown at the end of its --help (CLI11 footer).
// Kept in one table so that every subcommand, including those defined
// elsewhere, gets one; Cli.EveryHelpHasAnExample walks the whole tree.
#include <map>
#include <string>

#include "citymatch/apps/commands.h"

namespace citymatch {
namespace {

// Full subcommand path ("" for the program itself) -> example lines.
const std::map<std::string, std::string>& Examples() {
  static const std::map<std::string, std::string> kExamples = {
      {"",
       "citymatch demo\n"
       "  citymatch eval tum --data ../shared/data/tum_facade --method sift+flann --out "
       "results/tum_sift"},
      {"eval",
       "citymatch eval tum --data ../shared/data/tum_facade --method sift+flann --out "
       "results/tum_sift"},
      {"eval tum",
       "citymatch eval tum --data ../shared/data/tum_facade --pairs pairs_offline.txt "
       "--method sift+flann --out results/tum_sift"},
      {"eval hpatches",
       "citymatch eval hpatches --data ../shared/data/hpatches --method sift+flann --out "
       "results/hp_sift"},
      {"eval megadepth1500",
       "citymatch eval megadepth1500 --data ../shared/data/temple_md1500 --method sift+flann "
       "--out results/md_sift"},
      {"methods", "citymatch --weights-dir ../shared/weights methods"},
      {"synth",
       "citymatch synth --from ../shared/data/tum_facade/pairs.txt --out synth40 --max-pairs 40 "
       "--seed 1\n"
       "  citymatch synth --procedural --out street\n"
       "  citymatch synth --procedural --city 1000 --out city"},
      {"weights", "citymatch --weights-dir ../shared/weights weights list"},
      {"weights list", "citymatch --weights-dir ../shared/weights weights list"},
      {"weights verify", "citymatch --weights-dir ../shared/weights weights verify"},
      {"weights fetch", "citymatch weights fetch aliked-n16"},
      {"citygml",
       "citymatch citygml extract ../shared/data/citygml/plateau/*.gml --target-crs EPSG:6677 "
       "--out facades"},
      {"citygml extract",
       "citymatch citygml extract ../shared/data/citygml/plateau/*.gml --target-crs EPSG:6677 "
       "--out facades\n"
       "  citymatch citygml extract building_citygml3.gml --surfaces all --out facades3"},
      {"pairs",
       "citymatch pairs --facades facades --cameras cameras.txt --out pairs.txt --occlusion"},
      {"localize",
       "citymatch localize --facades facades --image img.jpg --camera cam.json "
       "--prior-position 691018.4 5335994.9 516.9 --prior-radius 20 --out pose.json"},
      {"bench",
       "citymatch --weights-dir ../shared/weights bench extract --method aliked+nn --size 1600"},
      {"bench extract",
       "citymatch --weights-dir ../shared/weights bench extract --method aliked+nn --size 1600 "
       "--repeat 5"},
      {"bench match",
       "citymatch --weights-dir ../shared/weights bench match --method xfeat+lighterglue "
       "--keypoints 2048"},
      {"bench render", "citymatch bench render --data ../shared/data/tum_facade --size 1600"},
      {"bench facades", "citymatch bench facades --facades city_100000 --repeat 3 --priors 50"},
      {"compare",
       "citymatch compare results/tum_sift results/tum_orb --format md --out table.md  "
       "(also writes table.png)"},
      {"demo", "citymatch demo\n  citymatch --weights-dir ../shared/weights demo --max-pairs 10"},
      {"merge",
       "citymatch eval hpatches --data ../shared/data/hpatches --method sift+flann --shard 0/2 "
       "--out r/s0\n"
       "  citymatch eval hpatches --data ../shared/data/hpatches --method sift+flann --shard 1/2 "
       "--out r/s1\n"
       "  citymatch merge r/hpatches_sift r/s0 r/s1"},
  };
  return kExamples;
}

void AddTo(CLI::App* app, const std::string& path) {
  auto it = Examples().find(path);
  if (it != Examples().end()) app->footer("\nExample:\n  " + it->second + "\n");
  for (CLI::App* sub : app->get_subcommands([](CLI::App*) { return true; })) {
    AddTo(sub, path.empty() ? sub->get_name() : path + " " + sub->get_name());
  }
}

}  // namespace

void AddHelpExamples(CLI::App* app) { AddTo(app, ""); }

}  // namespace citymatch
