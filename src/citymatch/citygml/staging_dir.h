#pragma once

#include <string>
#include <vector>

namespace citymatch {

// A temporary folder beside an output folder: files are written there and
// moved into the output only by Commit(), so a run that fails half-way
// leaves the output as it was. The folder is removed when the object goes
// out of scope (after a commit it is empty).
class StagingDir {
 public:
  explicit StagingDir(const std::string& out_dir);
  ~StagingDir();
  StagingDir(const StagingDir&) = delete;
  StagingDir& operator=(const StagingDir&) = delete;

  // Where to write the output file `name` until the commit.
  std::string Path(const std::string& name) const;
  // Moves every staged file into the output folder (created as needed),
  // each by a rename, so a file there is always whole; the files named in
  // `last` go last, in that order (the index files that point at the
  // others). Error naming the file when a move fails.
  void Commit(const std::vector<std::string>& last);

 private:
  std::string out_dir_;
  std::string dir_;
};

}  // namespace citymatch
