#include "facetensor/core/blas_threads.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

extern "C" {
int openblas_get_num_threads(void);
void openblas_set_num_threads(int);
}

namespace facetensor {

int blas_threads() { return std::max(openblas_get_num_threads(), 1); }

void set_blas_threads(int n) { openblas_set_num_threads(std::max(n, 1)); }

void parallel_tasks(int n, const std::function<void(int)>& task) {
  const int before = blas_threads();
  const int workers = std::min(before, n);
  if (workers <= 1) {
    for (int i = 0; i < n; ++i) task(i);
    return;
  }
  struct Restore {
    int threads;
    ~Restore() { openblas_set_num_threads(threads); }
  } restore{before};
  openblas_set_num_threads(1);
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (int i; (i = next++) < n;) {
      try {
        task(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = n;  // stop handing out tasks
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < workers; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace facetensor
