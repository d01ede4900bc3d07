#pragma once
// The thread policy of the core: a `threads` argument of 0 means "as many as this process is
// allowed to run on" (its CPU affinity mask, as set by taskset, cgroups or a batch scheduler),
// never the machine's core count; n >= 1 means exactly n.

namespace facetensor {

// The CPUs this process may run on (sched_getaffinity), or std::thread::hardware_concurrency()
// where that is unavailable; at least 1.
int available_threads();

// requested >= 1 as it is, 0 as available_threads(); throws InputError (naming where) if negative.
int resolve_threads(int requested, const char* where);

}  // namespace facetensor
