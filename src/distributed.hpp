#pragma once
// Independent jobs spread over the processes of a ProcessGroup: each process runs its share on
// its threads, writes those results as bytes, and every process reads everyone's, so all end
// with every result (and so take the same decisions after them).
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "gameplan/process_group.hpp"
#include "gameplan/solvers/altro.hpp"
#include "gameplan/types.hpp"
#include "parallel.hpp"

namespace gameplan::detail {

class ByteWriter {
 public:
  void put(double v) { append(&v, sizeof v); }
  void put(long long v) { append(&v, sizeof v); }
  void put(int v) { put(static_cast<long long>(v)); }
  void put(bool v) { put(static_cast<long long>(v)); }
  void put(const std::string& s) {
    put(static_cast<long long>(s.size()));
    bytes_.append(s);
  }
  void put(const Mat& m) {
    put(static_cast<long long>(m.rows()));
    put(static_cast<long long>(m.cols()));
    append(m.data(), sizeof(double) * static_cast<size_t>(m.size()));
  }
  const std::string& bytes() const { return bytes_; }

 private:
  void append(const void* p, size_t n) {
    if (n > 0) bytes_.append(static_cast<const char*>(p), n);  // (an empty matrix's data may be null)
  }
  std::string bytes_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  double real() {
    double v;
    take(&v, sizeof v);
    return v;
  }
  long long whole() {
    long long v;
    take(&v, sizeof v);
    return v;
  }
  int integer() { return static_cast<int>(whole()); }
  bool flag() { return whole() != 0; }
  std::string text() {
    const auto n = static_cast<size_t>(whole());
    check(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  Mat matrix() {
    const auto rows = static_cast<Eigen::Index>(whole()), cols = static_cast<Eigen::Index>(whole());
    Mat m(rows, cols);
    take(m.data(), sizeof(double) * static_cast<size_t>(m.size()));
    return m;
  }

 private:
  void check(size_t n) const {
    if (pos_ + n > bytes_.size()) throw std::runtime_error("process group: a result arrived truncated");
  }
  void take(void* p, size_t n) {
    check(n);
    if (n == 0) return;
    std::memcpy(p, bytes_.data() + pos_, n);
    pos_ += n;
  }
  const std::string& bytes_;
  size_t pos_ = 0;
};

/// What the callers exchange of a potential solve (every field a caller reads).
inline void put_result(ByteWriter& w, const AltroResult& r) {
  w.put(static_cast<int>(r.status));
  w.put(r.outer_iterations);
  w.put(r.inner_iterations);
  w.put(r.gradient_norm);
  w.put(r.roundoff_limited);
  const LinearSolveStats& ls = r.linear_solve;
  w.put(static_cast<int>(ls.used));
  w.put(ls.riccati_flops);
  w.put(ls.matrix_nonzeros);
  w.put(ls.factor_nonzeros);
  w.put(ls.factor_flops);
  w.put(ls.analyses);
  w.put(ls.ordering);
  w.put(ls.factorization);
  const StepStats& st = r.steps;
  for (long long v : {st.accepted, st.full, st.short_steps, st.regularized, st.refused, st.not_factored, st.ratios}) w.put(v);
  w.put(st.sum_log2_alpha);
  w.put(st.sum_log10_ratio);
}

inline AltroResult get_result(ByteReader& r) {
  AltroResult a;
  a.status = static_cast<SolveStatus>(r.integer());
  a.outer_iterations = r.integer();
  a.inner_iterations = r.integer();
  a.gradient_norm = r.real();
  a.roundoff_limited = r.flag();
  LinearSolveStats& ls = a.linear_solve;
  ls.used = static_cast<LinearSolver>(r.integer());
  ls.riccati_flops = r.real();
  ls.matrix_nonzeros = r.real();
  ls.factor_nonzeros = r.real();
  ls.factor_flops = r.real();
  ls.analyses = r.whole();
  ls.ordering = r.text();
  ls.factorization = r.text();
  StepStats& st = a.steps;
  for (long long* v : {&st.accepted, &st.full, &st.short_steps, &st.regularized, &st.refused, &st.not_factored, &st.ratios}) *v = r.whole();
  st.sum_log2_alpha = r.real();
  st.sum_log10_ratio = r.real();
  return a;
}

/// Runs job(0..n-1): without a group (or with one process) all on this process's threads;
/// otherwise job i on process owner(i) only, after which save(i, writer) packs its result there
/// and load(i, reader) unpacks it on every other process. A job that throws makes every process
/// throw the same error (the lowest rank's), so none waits for an exchange that never comes.
template <class Owner, class Job, class Save, class Load>
void run_distributed(const ProcessGroup* group, int n, const Owner& owner, const Job& job, const Save& save,
                     const Load& load) {
  if (!group || group->size() <= 1) {
    run_parallel(n, job);
    return;
  }
  const int rank = group->rank(), size = group->size();
  std::vector<int> mine;
  for (int i = 0; i < n; ++i)
    if (owner(i) % size == rank) mine.push_back(i);
  std::string error;
  bool invalid_input = false;
  try {
    run_parallel(static_cast<int>(mine.size()), [&](int m) { job(mine[static_cast<size_t>(m)]); }, group->threads());
  } catch (const std::invalid_argument& e) {
    error = e.what();
    invalid_input = true;
  } catch (const std::exception& e) {
    error = std::string(e.what()) + " (process " + std::to_string(rank) + ")";
  }
  ByteWriter w;
  w.put(error);
  w.put(invalid_input);
  if (error.empty())
    for (int i : mine) save(i, w);
  const std::vector<std::string> all = group->all_gather(w.bytes());
  if (static_cast<int>(all.size()) != size)
    throw std::runtime_error("process group: " + std::to_string(all.size()) + " answers from " +
                             std::to_string(size) + " processes");
  for (const std::string& bytes : all) {
    ByteReader r(bytes);
    const std::string e = r.text();
    if (e.empty()) continue;
    if (r.flag()) throw std::invalid_argument(e);
    throw std::runtime_error(e);
  }
  for (int p = 0; p < size; ++p) {
    if (p == rank) continue;
    ByteReader r(all[static_cast<size_t>(p)]);
    r.text();
    r.flag();
    for (int i = 0; i < n; ++i)
      if (owner(i) % size == p) load(i, r);
  }
}

/// The same with job i on process i mod size.
template <class Job, class Save, class Load>
void run_distributed(const ProcessGroup* group, int n, const Job& job, const Save& save, const Load& load) {
  run_distributed(group, n, [](int i) { return i; }, job, save, load);
}

}  // namespace gameplan::detail
