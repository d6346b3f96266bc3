#include "mpi_session.hpp"

#include <algorithm>
#include <cstdlib>
#include <string>
#include <thread>

#ifdef GAMEPLAN_WITH_MPI
#include <mpi.h>
#endif

namespace gameplan::cli {

// The PMPI_ names of MPI's profiling interface throughout: Debian's sequential MUMPS (under
// IPOPT) exports dummy MPI_Init, MPI_Comm_rank, MPI_Finalize ... that would shadow OpenMPI's.

MpiSession::MpiSession() {
#ifdef GAMEPLAN_WITH_MPI
  if (std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE")) {
    // A rank that waits for the others' share yields its core instead of polling on it (ranks
    // on one machine: the others' solves need it). The user's own setting wins.
    setenv("OMPI_MCA_mpi_yield_when_idle", "1", 0);
    PMPI_Init(nullptr, nullptr);
    PMPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    PMPI_Comm_size(MPI_COMM_WORLD, &ranks_);
    active_ = true;
    if (const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) {
      const int on_machine = std::max(1, std::atoi(local));
      threads_ = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / on_machine);
    }
  }
#endif
}

MpiSession::~MpiSession() {
#ifdef GAMEPLAN_WITH_MPI
  if (active_) PMPI_Finalize();
#endif
}

namespace {

#ifdef GAMEPLAN_WITH_MPI
std::vector<int> displacements(const std::vector<int>& lengths) {
  std::vector<int> offsets(lengths.size(), 0);
  for (size_t r = 1; r < lengths.size(); ++r) offsets[r] = offsets[r - 1] + lengths[r - 1];
  return offsets;
}

std::vector<std::string> split(const std::string& all, const std::vector<int>& lengths,
                               const std::vector<int>& offsets) {
  std::vector<std::string> out;
  for (size_t r = 0; r < lengths.size(); ++r)
    out.push_back(all.substr(static_cast<size_t>(offsets[r]), static_cast<size_t>(lengths[r])));
  return out;
}
#endif

}  // namespace

std::vector<std::string> MpiSession::all_gather(const std::string& mine) const {
  if (!active_) return {mine};
#ifdef GAMEPLAN_WITH_MPI
  int length = static_cast<int>(mine.size());
  std::vector<int> lengths(static_cast<size_t>(ranks_));
  PMPI_Allgather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, MPI_COMM_WORLD);
  const std::vector<int> offsets = displacements(lengths);
  std::string all(static_cast<size_t>(offsets.back() + lengths.back()), '\0');
  PMPI_Allgatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR,
                  MPI_COMM_WORLD);
  return split(all, lengths, offsets);
#else
  return {mine};
#endif
}

std::vector<std::string> MpiSession::gather(const std::string& mine) const {
  if (!active_) return {mine};
#ifdef GAMEPLAN_WITH_MPI
  int length = static_cast<int>(mine.size());
  std::vector<int> lengths(static_cast<size_t>(ranks_));
  PMPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  const std::vector<int> offsets = displacements(lengths);
  std::string all;
  if (rank_ == 0) all.resize(static_cast<size_t>(offsets.back() + lengths.back()));
  PMPI_Gatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR, 0,
               MPI_COMM_WORLD);
  if (rank_ != 0) return {};
  return split(all, lengths, offsets);
#else
  return {mine};
#endif
}

}  // namespace gameplan::cli
