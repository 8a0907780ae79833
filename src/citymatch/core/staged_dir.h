#pragma once

#include <string>
#include <vector>

namespace citymatch {

// The files of one result, committed together: they are written into a
// staging folder inside `dir` and moved into place by Commit(), the files
// named in `last` (the summary, which carries checksums of the others) after
// everything else. A result that fails before Commit() leaves `dir` as it
// was: the destructor removes the staging folder.
class StagedDir {
 public:
  explicit StagedDir(const std::string& dir);
  ~StagedDir();
  StagedDir(const StagedDir&) = delete;
  StagedDir& operator=(const StagedDir&) = delete;

  // Where to write the staged files (relative names map to `dir`).
  const std::string& path() const { return staging_; }

  // Moves every staged entry into `dir`: a file replaces the file of that
  // name (rename), a folder replaces the whole folder of that name (so no
  // picture of an earlier run stays beside the new ones). Entries named in
  // `last` move last, in the order given. Error naming the entry.
  void Commit(const std::vector<std::string>& last);

 private:
  std::string dir_;
  std::string staging_;
  bool committed_ = false;
};

}  // namespace citymatch
