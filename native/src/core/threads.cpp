#include "facetensor/core/threads.h"

#include <algorithm>
#include <string>
#include <thread>

#if defined(__linux__)
#include <sched.h>
#endif

#include "facetensor/core/errors.h"

namespace facetensor {

int available_threads() {
#if defined(__linux__)
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(CPU_COUNT(&set), 1);
#endif
  return std::max(int(std::thread::hardware_concurrency()), 1);
}

int resolve_threads(int requested, const char* where) {
  if (requested < 0)
    throw InputError(std::string(where) + ": threads must be >= 0 (0: all this process may use), got " +
                     std::to_string(requested));
  return requested == 0 ? available_threads() : requested;
}

}  // namespace facetensor
