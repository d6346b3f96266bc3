#pragma once
// MPI for the command-line tool, started only when mpirun launched it: a plain `gameplan`
// never initialises MPI. The library knows only ProcessGroup; this is that group over ranks.
#include <string>
#include <vector>

#include "gameplan/process_group.hpp"

namespace gameplan::cli {

class MpiSession : public ProcessGroup {
 public:
  MpiSession();
  ~MpiSession() override;
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  /// Launched by mpirun with more than one rank: the command's work is shared.
  bool active() const { return active_ && ranks_ > 1; }
  int rank() const override { return rank_; }
  int size() const override { return ranks_; }
  /// The machine's hardware threads over the ranks mpirun started on it.
  int threads() const override { return threads_; }
  std::vector<std::string> all_gather(const std::string& mine) const override;
  /// Rank 0 gets every rank's bytes (its own first), the others an empty list.
  std::vector<std::string> gather(const std::string& mine) const;

 private:
  int rank_ = 0, ranks_ = 1, threads_ = 0;
  bool active_ = false;
};

}  // namespace gameplan::cli
