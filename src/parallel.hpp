#pragma once
// Independent jobs on threads: the certificate's agents, the interaction groups' solves.
#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace gameplan::detail {

/// Runs job(0..n-1) on up to hardware_concurrency() threads (or max_threads, when positive),
/// the calling one included, each taking the next index; rethrows the first exception once all
/// have finished.
template <class Job>
void run_parallel(int n, const Job& job, int max_threads = 0) {
  const int available = max_threads > 0 ? max_threads : static_cast<int>(std::thread::hardware_concurrency());
  const int threads = std::max(1, std::min(n, available));
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    for (int i = next++; i < n; i = next++) {
      try {
        job(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace gameplan::detail
