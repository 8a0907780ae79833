// citymatch citygml extract
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/citygml/extract.h"

namespace citymatch {

void AddCitygmlCommands(CLI::App* app, CommandList* commands) {
  CLI::App* citygml = app->add_subcommand("citygml", "read textured city models");
  citygml->require_subcommand(1);
  auto ex = std::make_shared<ExtractOptions>();
  CLI::App* extract = citygml->add_subcommand(
      "extract",
      "write one facade image per textured surface + texture_coords.json + facades.json");
  extract->add_option("models", ex->models, "CityGML (.gml, .xml) or CityJSON (.json) files")
      ->required();
  extract->add_option("--out", ex->out_dir, "output folder (a facades folder in the seed layout)")
      ->required();
  extract->add_option("--theme", ex->theme, "appearance theme (default: every theme)");
  extract->add_option("--surfaces", ex->surfaces, "wall, roof, ground, other or all")
      ->check(CLI::IsMember({"wall", "roof", "ground", "other", "all"}))
      ->capture_default_str();
  extract
      ->add_option("--min-texture-px", ex->min_texture_px, "skip crops narrower or lower than N px")
      ->capture_default_str();
  extract->add_option("--min-area", ex->min_area, "skip surfaces smaller than M2 square metres")
      ->capture_default_str();
  extract
      ->add_option("--max-blank", ex->max_blank,
                   "skip surfaces whose texture is blank (black, white, uniform) above F")
      ->capture_default_str();
  extract->add_option("--target-crs", ex->target_crs,
                      "transform every coordinate with PROJ, e.g. EPSG:25832 or EPSG:6677");
  extract
      ->add_option("--height-offset", ex->height_offset,
                   "metres added to every height (height-system differences)")
      ->capture_default_str();
  extract->add_flag("--allow-outside-textures", ex->allow_outside_textures,
                    "read textures outside the model file's folder (../, absolute paths, "
                    "symlinks); by default such surfaces are skipped with a warning");
  commands->push_back({extract, [ex] {
                         const ExtractReport report = RunCitygmlExtract(*ex);
                         std::cout << report.Format();
                         return report.ok() ? 0 : 1;
                       }});
}

}  // namespace citymatch
