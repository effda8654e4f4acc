// Memory a run will need, estimated before anything is allocated, against what this machine
// still allows; a run that would not fit is refused with both numbers instead of being killed
// by the kernel hours later (docs/reliability.md, "Resource limits").
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "runtime/io/config.hpp"

namespace tamp {

// Bytes this process may still allocate, and where that number comes from.
struct MemoryLimit {
  double bytes = 0.0;
  std::string source;  // "MemAvailable", "cgroup memory.max", "TAMP_MEMORY_LIMIT"
};

// One cgroup level on the way from this process's cgroup to the root (v2: memory.max,
// memory.current; v1: memory.limit_in_bytes, memory.usage_in_bytes), bytes; max < 0: no limit.
struct CgroupMemory {
  double max = -1.0, current = 0.0;
  double inactive_file = 0.0;  // page cache counted in current that the kernel reclaims first
};

// The limit from the texts of /proc/meminfo and the cgroup levels, and the value of the
// environment variable TAMP_MEMORY_LIMIT (empty: unset). Rules:
//   machine: MemAvailable (the kernel's estimate of what can be allocated without swapping,
//            reclaimable page cache and slab included, so nothing is added to it); without it
//            (kernels before 3.14) MemFree + Cached + SReclaimable; never above MemTotal;
//   cgroup:  at every level with a limit, max - (current - inactive_file); the smallest wins;
//   TAMP_MEMORY_LIMIT: bytes ("8e9", "512M", "16G"; K, M, G, T are powers of 1000) that this
//            process may hold in all, replacing both; own_rss is subtracted from it.
// Throws std::runtime_error for a TAMP_MEMORY_LIMIT that is not a positive size.
MemoryLimit memory_limit_from(const std::string& meminfo, const std::vector<CgroupMemory>& cgroups,
                              const std::string& env_limit, double own_rss);
// The same from /proc/meminfo, /proc/self/cgroup (v2 and v1 hierarchies under /sys/fs/cgroup),
// /proc/self/statm and the environment.
MemoryLimit machine_memory_limit();

// "260 GB", "23 GB", "4.1 GB", "640 MB" (powers of 1000, two significant figures or more).
std::string bytes_text(double bytes);

// Peak bytes `tamp run` adds for n particles (model and measurements: docs/reliability.md):
// the particle store, the pair list and its per-pair contact state, the transients of a
// rebuild, the checkpoint image (three times: StateIO, its write copy and that copy's growth)
// when checkpoints are on,
// and the result file's copies. pairs_per_particle from pair_list_density().
struct RunMemory {
  double pairs_per_particle = 0.0;
  double scene = 0.0;       // bytes held through the run
  double transient = 0.0;   // bytes of the largest phase on top of it
  double total() const;     // with the fixed overhead
};
RunMemory run_memory(std::int64_t n, double pairs_per_particle, bool checkpoints);
// Pair-list entries per particle of a dense sample: 4.5 at the automatic skin (0.1 of the
// smallest diameter), growing as the cube of (smallest diameter + skin), at most (n - 1) / 2.
double pair_list_density(std::int64_t n, double smallest_diameter, double skin);
// Bytes of the linear probe's solve (runtime/stages/linear_probe/linear_probe.cpp) on `kept` load-bearing particles
// with `contacts` contacts among them (all_contacts in the whole sample): the triplets, the
// sparse matrix and its regularised copy, and the LDLT factor, whose fill grows as
// unknowns^1.75 (measured; docs/reliability.md).
double linear_probe_memory(std::int64_t kept, std::int64_t contacts, std::int64_t all_contacts);

// Refuses (std::runtime_error, one line) a run of cfg that would not fit: generated samples
// from sample.particles, packings from their header line, before anything is read or
// allocated. For probe.method = "linear" it warns on stderr when the solve would not fit if
// every particle carried load (the probe checks the real network before it assembles).
void check_run_memory(const Config& cfg, const MemoryLimit& limit);

// "WHAT needs about X (estimate), this machine allows Y (SOURCE); REMEDY" when need > limit.
void check_memory(const std::string& what, double need, const MemoryLimit& limit,
                  const std::string& remedy);

// Cores this process can use that nothing else is using: the CPUs it may run on (`allowed`,
// the numbers N of its affinity mask) less the cores' worth of time those CPUs spent busy
// between two samples of /proc/stat (their "cpuN" lines), rounded, at least 1. A default
// thread count from it keeps a run from waiting at every barrier for a thread that shares its
// core with another process (docs/reliability.md, "A loaded machine"). Pure function of the
// texts; a CPU without a line in both counts as idle.
int free_cores_from(const std::string& stat0, const std::string& stat1,
                    const std::vector<int>& allowed);
// The same from /proc/stat sampled `sample_s` seconds apart and sched_getaffinity.
int free_cores(double sample_s = 0.1);

}  // namespace tamp
