#pragma once

// `mpirun -np N citymatch eval ...`: rank k evaluates shard k/N into
// OUT/ranks/k, every rank's records are gathered on rank 0 over MPI (no
// shared file system needed), and rank 0 writes the one result, as `merge`
// would. Built with CITYMATCH_MPI (OpenMPI); without it, or outside mpirun,
// there is one rank.

#include <string>
#include <vector>

namespace citymatch {

// MPI_Init when the program was built with MPI and started by mpirun;
// MPI_Finalize at the end.
class MpiSession {
 public:
  MpiSession(int* argc, char*** argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
};

int MpiRank();       // 0 without MPI
int MpiSize();       // 1 without MPI
int MpiLocalSize();  // ranks on this machine (1 without MPI)

// Every rank's `payload`, in rank order, on rank 0 (an empty list on the
// others).
std::vector<std::string> MpiGatherToRoot(const std::string& payload);

}  // namespace citymatch
