#include "citymatch/apps/mpi_eval.h"

#include <cstdlib>
#include <limits>

#include "citymatch/core/error.h"

#ifdef CITYMATCH_WITH_MPI
#include <mpi.h>
#endif

namespace citymatch {
namespace {

bool g_mpi = false;

// Started by mpirun (OpenMPI sets these for every rank).
bool UnderMpirun() { return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr; }

}  // namespace

MpiSession::MpiSession(int* argc, char*** argv) {
#ifdef CITYMATCH_WITH_MPI
  if (UnderMpirun()) {
    MPI_Init(argc, argv);
    g_mpi = true;
  }
#else
  (void)argc;
  (void)argv;
#endif
}

MpiSession::~MpiSession() {
#ifdef CITYMATCH_WITH_MPI
  if (g_mpi) MPI_Finalize();
#endif
}

int MpiRank() {
  int rank = 0;
#ifdef CITYMATCH_WITH_MPI
  if (g_mpi) MPI_Comm_rank(MPI_COMM_WORLD, &rank);
#endif
  return rank;
}

int MpiSize() {
  int size = 1;
#ifdef CITYMATCH_WITH_MPI
  if (g_mpi) MPI_Comm_size(MPI_COMM_WORLD, &size);
#endif
  return size;
}

int MpiLocalSize() {
  if (!g_mpi) return 1;
  const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
  const int n = local ? std::atoi(local) : 1;
  return n > 0 ? n : 1;
}

std::vector<std::string> MpiGatherToRoot(const std::string& payload) {
#ifdef CITYMATCH_WITH_MPI
  if (g_mpi) {
    const int size = MpiSize(), rank = MpiRank();
    if (payload.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
      ThrowError("MPI: a rank's records exceed 2 GiB; use --shard and merge instead");
    }
    int length = static_cast<int>(payload.size());
    std::vector<int> lengths(size), offsets(size);
    MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    std::string all;
    if (rank == 0) {
      long total = 0;
      for (int r = 0; r < size; ++r) {
        offsets[r] = static_cast<int>(total);
        total += lengths[r];
      }
      if (total > std::numeric_limits<int>::max()) {
        ThrowError("MPI: the gathered records exceed 2 GiB; use --shard and merge instead");
      }
      all.resize(total);
    }
    MPI_Gatherv(payload.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(),
                MPI_CHAR, 0, MPI_COMM_WORLD);
    std::vector<std::string> out;
    if (rank == 0) {
      for (int r = 0; r < size; ++r) out.push_back(all.substr(offsets[r], lengths[r]));
    }
    return out;
  }
#endif
  return {payload};
}

}  // namespace citymatch
