#pragma once
// Several processes working on one solve (MPI ranks under mpirun, or anything else that can
// exchange bytes): every process runs the same solve, each does its share of the independent
// jobs (interaction groups, solo optima, the certificate's agents) and the results are
// exchanged, so that every process holds every result and the answer is the one a single
// process gives. The library knows no MPI: the command-line tool implements this over it.
#include <string>
#include <vector>

namespace gameplan {

class ProcessGroup {
 public:
  virtual ~ProcessGroup() = default;
  /// This process's index, 0 .. size() - 1.
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// How many threads this process may run its share on (0: every hardware thread). Processes
  /// that share a machine split its cores instead of each taking all of them.
  virtual int threads() const { return 0; }
  /// Called by every process with its own bytes; returns every process's, in rank order.
  virtual std::vector<std::string> all_gather(const std::string& mine) const = 0;
};

}  // namespace gameplan
