#include "cli/evolve_islands.hpp"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>

#include "base/log.hpp"
#include "cli/commands.hpp"
#include "cli/stop_signal.hpp"
#include "cluster/wire.hpp"
#include "evolution/steady_state.hpp"
#include "sim/evaluation.hpp"

namespace regait::cli {

namespace {

using Clock = std::chrono::steady_clock;
using evolution::Champion;
using evolution::Member;
using evolution::StatsRow;

constexpr const char* kStatsHeader = "tournament,best_fitness,tournament_best_fitness,mean_length,best_distance_m,evaluations\n";

// --- what ranks send each other -------------------------------------------------------

void put_lineage(cluster::Writer& out, const std::optional<evolution::Parents>& parents) {
  out.put(parents.has_value());
  if (parents) out.put(parents->first).put(parents->second);
}

std::optional<evolution::Parents> get_lineage(cluster::Reader& in) {
  if (!in.get<bool>()) return std::nullopt;
  evolution::Parents parents;
  parents.first = in.get_string();
  parents.second = in.get_string();
  return parents;
}

std::string encode_members(const std::vector<Member>& members) {
  cluster::Writer out;
  out.put(static_cast<std::uint64_t>(members.size()));
  for (const Member& m : members) {
    out.put(evolution::to_text(m.genome)).put(*m.outcome);
    put_lineage(out, m.parents);
  }
  return out.take();
}

std::vector<Member> decode_members(const std::string& bytes) {
  cluster::Reader in(bytes);
  std::vector<Member> members(in.get<std::uint64_t>());
  for (Member& m : members) {
    m.genome = evolution::parse_genome(in.get_string());
    m.outcome = in.get<evolution::Outcome>();
    m.parents = get_lineage(in);
  }
  return members;
}

// What an island tells rank 0 at the end of a round.
struct IslandReport {
  std::vector<StatsRow> rows;
  std::vector<Champion> bests;
  std::uint64_t evaluations = 0;
  std::uint64_t cache_hits = 0;
};

std::string encode(const IslandReport& report) {
  cluster::Writer out;
  out.put(report.evaluations).put(report.cache_hits).put(static_cast<std::uint64_t>(report.rows.size()));
  for (const StatsRow& row : report.rows) out.put(row);
  out.put(static_cast<std::uint64_t>(report.bests.size()));
  for (const Champion& c : report.bests) {
    out.put(evolution::to_text(c.genome)).put(c.outcome).put(c.tournament);
    put_lineage(out, c.parents);
  }
  return out.take();
}

IslandReport decode(const std::string& bytes) {
  cluster::Reader in(bytes);
  IslandReport report;
  report.evaluations = in.get<std::uint64_t>();
  report.cache_hits = in.get<std::uint64_t>();
  report.rows.resize(in.get<std::uint64_t>());
  for (StatsRow& row : report.rows) row = in.get<StatsRow>();
  report.bests.resize(in.get<std::uint64_t>());
  for (Champion& c : report.bests) {
    c.genome = evolution::parse_genome(in.get_string());
    c.outcome = in.get<evolution::Outcome>();
    c.tournament = in.get<std::uint64_t>();
    c.parents = get_lineage(in);
  }
  return report;
}

// --- rank 0: the islands' rounds merged into one run --------------------------------------

std::ofstream open_stats(const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
  out << kStatsHeader << std::setprecision(17);
  return out;
}

void write_row(std::ofstream& out, const StatsRow& row) {
  out << row.tournament << ',' << row.best_fitness << ',' << row.tournament_best_fitness << ',' << row.mean_length
      << ',' << row.best_distance_m << ',' << row.evaluations << '\n';
}

// The merged series: island r's tournament t is the run's tournament (t-1)·R + r + 1,
// so the rows interleave in a fixed order whatever the timing; each merged row carries
// the best of all islands' latest rows, their mean length and their evaluations summed.
class Merger {
 public:
  Merger(int islands, std::uint64_t quota, std::uint64_t max_tournaments, const std::filesystem::path& out_dir)
      : islands_(islands), quota_(quota), max_tournaments_(max_tournaments), latest_(static_cast<std::size_t>(islands)),
        merged_(open_stats(out_dir / "stats.csv")) {
    for (int r = 0; r < islands; ++r) {
      const auto dir = out_dir / ("island-" + std::to_string(r));
      std::filesystem::create_directories(dir);
      island_files_.push_back(open_stats(dir / "stats.csv"));
    }
  }

  std::uint64_t global_tournament(std::uint64_t island_tournament, int island) const noexcept {
    return (island_tournament - 1) * static_cast<std::uint64_t>(islands_) + static_cast<std::uint64_t>(island) + 1;
  }
  bool counts(std::uint64_t island_tournament, int island) const noexcept {
    return !(quota_ && island_tournament > quota_) &&
           !(max_tournaments_ && global_tournament(island_tournament, island) > max_tournaments_);
  }

  // The round's reports, by rank; `on_row` and `on_best` see the merged rows and every
  // new best of the whole run, in the run's order.
  template <typename OnRow, typename OnBest>
  void add_round(const std::vector<IslandReport>& reports, OnRow&& on_row, OnBest&& on_best) {
    std::vector<std::pair<std::uint64_t, const Champion*>> bests;  // (run's tournament, champion)
    std::size_t most = 0;
    for (int r = 0; r < islands_; ++r) {
      const IslandReport& report = reports[static_cast<std::size_t>(r)];
      most = std::max(most, report.rows.size());
      for (const Champion& c : report.bests)
        if (counts(c.tournament, r)) bests.emplace_back(global_tournament(c.tournament, r), &c);
      evaluations_[r] = report.evaluations;
      cache_hits_[r] = report.cache_hits;
    }
    for (std::size_t i = 0; i < most; ++i) {
      for (int r = 0; r < islands_; ++r) {
        const auto& rows = reports[static_cast<std::size_t>(r)].rows;
        if (i >= rows.size() || !(quota_ == 0 || rows[i].tournament <= quota_)) continue;
        write_row(island_files_[static_cast<std::size_t>(r)], rows[i]);
        latest_[static_cast<std::size_t>(r)] = rows[i];
        if (!counts(rows[i].tournament, r)) continue;
        StatsRow merged = rows[i];
        merged.tournament = global_tournament(rows[i].tournament, r);
        merged.mean_length = 0;
        merged.evaluations = 0;
        int known = 0;
        for (const auto& latest : latest_) {
          if (!latest) continue;
          ++known;
          if (latest->best_fitness > merged.best_fitness) {
            merged.best_fitness = latest->best_fitness;
            merged.best_distance_m = latest->best_distance_m;
          }
          merged.mean_length += latest->mean_length;
          merged.evaluations += latest->evaluations;
        }
        merged.mean_length /= known;
        write_row(merged_, merged);
        tournaments_ = merged.tournament;
        on_row(merged);
      }
    }
    std::stable_sort(bests.begin(), bests.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [tournament, champion] : bests) {
      if (best_ && !(evolution::selection_fitness(champion->outcome) > evolution::selection_fitness(best_->outcome)))
        continue;
      best_ = *champion;
      best_->tournament = tournament;
      on_best(*best_);
    }
    merged_.flush();
    for (auto& f : island_files_) f.flush();
  }

  const std::optional<Champion>& best() const noexcept { return best_; }
  std::uint64_t tournaments() const noexcept { return tournaments_; }
  std::uint64_t evaluations() const noexcept {
    std::uint64_t sum = 0;
    for (const auto& [r, n] : evaluations_) sum += n;
    return sum;
  }
  std::uint64_t cache_hits() const noexcept {
    std::uint64_t sum = 0;
    for (const auto& [r, n] : cache_hits_) sum += n;
    return sum;
  }

 private:
  int islands_;
  std::uint64_t quota_;
  std::uint64_t max_tournaments_;
  std::vector<std::optional<StatsRow>> latest_;
  std::map<int, std::uint64_t> evaluations_, cache_hits_;
  std::ofstream merged_;
  std::vector<std::ofstream> island_files_;
  std::optional<Champion> best_;
  std::uint64_t tournaments_ = 0;
};

// The best `count` of every island's top, by fitness (ties: the lower rank), each
// genome once.
std::vector<Member> merged_top(const std::vector<std::vector<Member>>& tops, std::size_t count) {
  std::vector<Member> all;
  for (const auto& top : tops) all.insert(all.end(), top.begin(), top.end());
  std::stable_sort(all.begin(), all.end(), [](const Member& a, const Member& b) {
    return evolution::selection_fitness(*a.outcome) > evolution::selection_fitness(*b.outcome);
  });
  std::vector<Member> result;
  std::set<std::string> seen;
  for (Member& m : all) {
    if (result.size() == count) break;
    if (seen.insert(evolution::content_hash(m.genome)).second) result.push_back(std::move(m));
  }
  return result;
}

}  // namespace

std::uint64_t island_seed(std::uint64_t seed, int rank) noexcept {
  if (rank == 0) return seed;
  // splitmix64 of (seed, rank): well apart for neighbouring seeds and ranks
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(rank);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

int evolve_islands(cluster::Session& session, const IslandRun& run, bool& interrupted) {
  interrupted = false;
  const int islands = session.size();
  const int rank = session.rank();
  const bool root = rank == 0;
  sim::RunConfig config = run.config;
  const int total_population = config.evolution.population_size;
  config.evolution.population_size = total_population / islands;
  if (config.evolution.population_size < 8) {
    throw std::invalid_argument("a population of " + std::to_string(total_population) + " over " +
                                std::to_string(islands) + " islands leaves fewer than 8 members to each");
  }
  const std::uint64_t quota =
      run.max_tournaments ? (run.max_tournaments + static_cast<std::uint64_t>(islands) - 1) / islands : 0;
  const std::uint64_t interval = std::max<std::uint64_t>(run.migration_interval, 1);

  const sim::SimEvaluator evaluator(run.model, config.evaluation);
  evolution::SteadyStateTournament island(config.evolution, evaluator, island_seed(run.seed, rank), run.threads,
                                          run.seed_genomes);
  IslandReport report;
  island.on_new_best([&](const Champion& c) { report.bests.push_back(c); });

  // rank 0 alone writes: the files, the archive, the lines
  std::optional<Merger> merger;
  std::unique_ptr<RunRecorder> archive;
  const std::filesystem::path best_path = run.out_dir / "best.genome";
  if (root) {
    std::filesystem::create_directories(run.out_dir);
    write_json_file(run.out_dir / "config.json", to_json(run.config));
    merger.emplace(islands, quota, run.max_tournaments, run.out_dir);
    if (run.archive) archive = std::make_unique<RunRecorder>(*run.archive);
    log::info("evolve.start", {{"seed", std::to_string(run.seed)}, {"islands", std::to_string(islands)},
                               {"threads_per_rank", std::to_string(run.threads)},
                               {"population", std::to_string(total_population)},
                               {"island_population", std::to_string(config.evolution.population_size)},
                               {"migration_interval", std::to_string(interval)},
                               {"migrants", std::to_string(run.migrants)}, {"model", run.model_path},
                               {"out", run.out_dir.string()}});
  }
  const auto on_best = [&](const Champion& c) {
    evolution::save_genome_file(c.genome, best_path.string());
    if (run.json_events) {
      nlohmann::json line = {{"event", "best"}, {"tournament", c.tournament},
                             {"genome", evolution::content_hash(c.genome)},
                             {"length", c.genome.size()}, {"outcome", evolution::to_json(c.outcome)}};
      std::cout << line.dump() << std::endl;
    }
    if (archive) archive->record_best(c);
  };
  const auto on_row = [&](const StatsRow& row) {
    if (archive) archive->record_stats(row);
  };

  const auto start = Clock::now();
  auto last_progress = start;
  double mean_length = island.population().mean_length();
  const auto progress = [&] {
    const double elapsed = seconds_since(start);
    const auto& best = merger->best();
    std::cerr << "tournament " << merger->tournaments() << "  evals/s "
              << fixed(static_cast<double>(merger->evaluations()) / std::max(elapsed, 1e-9), 1) << "  best_fitness "
              << (best ? fixed(best->outcome.fitness, 4) : "-") << "  best_distance "
              << (best ? fixed(best->outcome.distance_m, 3) : "-") << " m  mean_length " << fixed(mean_length, 1)
              << "  islands " << islands << "  elapsed " << fixed(elapsed, 0) << " s" << std::endl;
  };

  std::string stop_reason = "interrupted";
  std::vector<Member> final_top;
  std::uint64_t next_round = interval;
  try {
    while (true) {
      // this island's part of the round
      while (true) {
        if (stop_signal()) throw cluster::Interrupted("stopped by a signal");
        for (const StatsRow& row : island.step()) report.rows.push_back(row);
        if (quota && island.tournaments() >= quota) break;
        if (island.tournaments() >= next_round) break;
      }
      while (next_round <= island.tournaments()) next_round += interval;
      report.evaluations = island.evaluations();
      report.cache_hits = island.cache_hits();
      const std::vector<std::string> reports = session.gather(encode(report));
      report = IslandReport{};
      if (root) {
        std::vector<IslandReport> decoded;
        for (const auto& bytes : reports) decoded.push_back(decode(bytes));
        merger->add_round(decoded, on_row, on_best);
        mean_length = 0;
        for (const auto& d : decoded)
          if (!d.rows.empty()) mean_length += d.rows.back().mean_length / islands;
        if (!run.quiet && seconds_since(last_progress) >= 1.0) {
          progress();
          last_progress = Clock::now();
        }
      }
      const bool quota_done = quota && island.tournaments() >= quota;
      const bool out_of_time = root && run.max_minutes > 0 && seconds_since(start) >= run.max_minutes * 60;
      const bool walker = root && run.until_distance > 0 && merger->best() &&
                          walks(merger->best()->outcome, run.until_distance);
      if (session.any(quota_done || out_of_time || walker)) {
        stop_reason = quota_done ? "tournaments" : walker ? "distance" : "minutes";
        break;
      }
      if (islands > 1 && run.migrants > 0) island.immigrate(decode_members(session.ring(encode_members(island.emigrants(run.migrants)))));
    }
    const auto tops = session.gather(encode_members(island.population().top(RunRecorder::kFinalTop)));
    if (root) {
      std::vector<std::vector<Member>> decoded;
      for (const auto& bytes : tops) decoded.push_back(decode_members(bytes));
      final_top = merged_top(decoded, RunRecorder::kFinalTop);
    }
  } catch (const cluster::Interrupted& e) {
    // Ctrl-C or SIGTERM (mpirun sends it to every rank when one dies or it is stopped,
    // and kills them ~2 s later): rank 0 keeps what the rounds brought it
    interrupted = true;
    if (!root) return 0;
    log::warn("evolve.interrupted", {{"signal", stop_signal() == SIGINT ? "SIGINT" : "SIGTERM"},
                                     {"rank", std::to_string(rank)}, {"why", e.what()}});
    final_top = island.population().top(RunRecorder::kFinalTop);
  }
  if (!root) return 0;
  if (!run.quiet) progress();

  const auto& best = merger->best();
  if (archive) {
    archive->finish(final_top, best ? std::optional(evolution::content_hash(best->genome)) : std::nullopt,
                    stop_reason == "interrupted");
  }
  const double elapsed = seconds_since(start);
  nlohmann::json summary = {{"stopped_by", stop_reason},
                            {"on", "sim"},
                            {"seed", run.seed},
                            {"islands", {{"ranks", islands},
                                         {"island_population", config.evolution.population_size},
                                         {"migration_interval", interval},
                                         {"migrants", run.migrants},
                                         {"seeds", [&] {
                                            nlohmann::json seeds = nlohmann::json::array();
                                            for (int r = 0; r < islands; ++r) seeds.push_back(island_seed(run.seed, r));
                                            return seeds;
                                          }()}}},
                            {"threads", run.threads},
                            {"model", run.model_path},
                            {"model_hash", models::content_hash(*run.model)},
                            {"faults", run.model->faults.to_string()},
                            {"population", config.evolution.population_size * islands},
                            {"tournaments", merger->tournaments()},
                            {"evaluations", merger->evaluations()},
                            {"cache_hits", merger->cache_hits()},
                            {"elapsed_s", elapsed}};
  if (archive) {
    summary["archive"] = archive->path();
    summary["run"] = archive->run_id();
    summary["archive_rows"] = archive->rows_written();
    summary["archive_s"] = archive->seconds_spent();
  }
  if (best) {
    summary["best"] = {{"genome", evolution::content_hash(best->genome)},
                       {"tournament", best->tournament},
                       {"length", best->genome.size()},
                       {"outcome", evolution::to_json(best->outcome)}};
  }
  write_json_file(run.out_dir / "summary.json", summary);
  if (run.json_events) {
    std::cout << nlohmann::json{{"event", "finished"}, {"summary", summary}}.dump() << std::endl;
  } else if (!run.quiet) {
    std::cout << "stopped by " << stop_reason << " after " << merger->tournaments() << " tournaments on " << islands
              << " islands in " << fixed(elapsed, 0) << " s";
    if (best) {
      std::cout << "; best genome " << evolution::content_hash(best->genome).substr(0, 12) << " (tournament "
                << best->tournament << ", length " << best->genome.size() << "): fitness "
                << fixed(best->outcome.fitness, 4) << ", " << fixed(best->outcome.distance_m, 3) << " m, in "
                << best_path.string();
    }
    if (archive) std::cout << "; archive run " << archive->run_id() << " in " << archive->path();
    std::cout << std::endl;
  }
  log::info("evolve.done", {{"stopped_by", stop_reason}, {"tournaments", std::to_string(merger->tournaments())},
                            {"evaluations", std::to_string(merger->evaluations())},
                            {"elapsed_s", fixed(elapsed, 1)}, {"out", run.out_dir.string()}});
  return 0;
}

}  // namespace regait::cli
