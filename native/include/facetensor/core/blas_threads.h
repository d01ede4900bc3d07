#pragma once
// OpenBLAS's thread count. Many small independent problems (the tensor model's
// 21 pairwise fits, each around 800 x 800) run faster one per core, each with a
// single-threaded BLAS, than one after another with every BLAS call split
// across the cores (and waiting at every split).
#include <functional>

namespace facetensor {

// How many threads OpenBLAS uses (its default: one per core, or OPENBLAS_NUM_THREADS).
int blas_threads();

// Sets it (n >= 1) for the whole process: e.g. 1 in each worker of a batch that runs one job per core.
void set_blas_threads(int n);

// Runs task(0) ... task(n - 1) on up to blas_threads() threads, OpenBLAS single-threaded
// meanwhile (restored afterwards).
//
// Not thread-safe: OpenBLAS's thread count is one setting of the whole process, so while this
// runs every BLAS call of the process (from any thread) is single-threaded, and two calls of
// parallel_tasks (or one and set_blas_threads) at once from different threads can leave the
// count at 1 or at either caller's value. Call it from one thread at a time; the Python
// bindings hold no lock for it. Each task must be independent of the others; the
// first exception a task throws is rethrown once all have finished. With one thread,
// or one task, it simply runs them in order.
void parallel_tasks(int n, const std::function<void(int)>& task);

}  // namespace facetensor
