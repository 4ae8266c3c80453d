// `regait evolve --islands` under mpirun or srun (docs/cluster.md): the island model.
// Each rank evolves one island, a steady-state population as a plain run does; every
// `migration_interval` tournaments (a round) the islands meet: rank 0 gathers their
// statistics and new bests (it alone writes files and the archive), and each island
// sends its `migrants` best members to the next rank in a ring, where they replace the
// worst. Deterministic for a seed and a number of ranks: the rounds are collective and
// nothing in them depends on timing (only --minutes and signals do, as in a plain run).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli/run_recorder.hpp"
#include "cluster/session.hpp"
#include "evolution/genome.hpp"
#include "models/robot_model.hpp"
#include "sim/run_config.hpp"

namespace regait::cli {

// What `regait evolve` has read off its command line, for a run over ranks.
struct IslandRun {
  sim::RunConfig config;  // population_size: the total over all islands
  std::uint64_t seed = 1;
  int threads = 1;                    // per rank
  std::uint64_t max_tournaments = 0;  // in all, over the islands (0: no limit)
  double max_minutes = 0;             // 0: no limit
  double until_distance = 0;          // m: stop once the best walks it (0: never)
  std::filesystem::path out_dir;
  std::string model_path;
  std::shared_ptr<const models::RobotModel> model;
  std::vector<evolution::Genome> seed_genomes;  // every island starts with them
  std::optional<RecordedRun> archive;           // rank 0 records the run there
  bool json_events = false;
  bool quiet = false;
  std::uint64_t migration_interval = 50;  // tournaments of each island between rounds
  std::size_t migrants = 4;
};

// Whether `outcome` walks at least `distance_m` without falling (--until-distance).
inline bool walks(const evolution::Outcome& outcome, double distance_m) noexcept {
  return outcome.distance_m >= distance_m && !outcome.fell && !outcome.diverged;
}

// The seed of island `rank`: island 0 evolves with the run's seed, so one rank is the
// plain run; the others with seeds mixed from it.
std::uint64_t island_seed(std::uint64_t seed, int rank) noexcept;

// Runs this rank's island to the end; returns the exit status (rank 0's says how the
// run went; the others' 0). `interrupted` says whether a signal ended this rank's part
// early: the other ranks may then wait for it, and the caller ends the job (rank 0 has
// written what it had by then). Throws what a plain run would (bad seeds, an unwritable
// directory: the caller ends the job).
int evolve_islands(cluster::Session& session, const IslandRun& run, bool& interrupted);

}  // namespace regait::cli
