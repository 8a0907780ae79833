#pragma once

// Joining the shards of an eval (--shard K/N) into one result.

#include <string>
#include <vector>

namespace citymatch {

// Checks that `shard_dirs` are the N shards of one run (the same
// configuration, pair count and command; every K from 0 to N-1 once) and
// that each holds the records of all its pairs; Error naming every shard and
// pair that is missing otherwise. Then copies the records into
// OUT/records/<config>/ and returns the eval command (its arguments, without
// --out) that, run with `--out out_dir`, reuses them all and writes exactly
// the result one process would have written.
std::vector<std::string> PrepareShardMerge(const std::string& out_dir,
                                           const std::vector<std::string>& shard_dirs);

// `args` without "--out V", "--out=V", "--shard V" and "--shard=V".
std::vector<std::string> WithoutOutAndShard(const std::vector<std::string>& args);

// A shard folder's manifest and records (not its cache) as one string, and
// back into `dir` (Error for a malformed pack or a path leaving `dir`): how
// MPI ranks send their shards to rank 0.
std::string PackShardFolder(const std::string& dir);
void UnpackShardFolder(const std::string& pack, const std::string& dir);

// "K/N" with 0 <= K < N into (K, N); Error otherwise.
void ParseShard(const std::string& text, int* index, int* count);

}  // namespace citymatch
