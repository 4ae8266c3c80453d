#include "storage/archive.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <sys/wait.h>
#include <unistd.h>

#include "sqlite_raw.hpp"
#include "storage_test_util.hpp"
#include "tests/common/child_guard.hpp"

namespace regait::storage {
namespace {

using testing::genome_of;
using testing::hash_of;
using testing::numbers_of;
using testing::error_of;
using testing::TempDir;
using Kind = StorageError::Kind;

constexpr const char* kSim = "regait-0.1.0/ode-0.16";
constexpr const char* kModel = "m0de1hash";

class ArchiveTest : public ::testing::Test {
 protected:
  TempDir dir;
  std::string path = dir.file("archive.db");
  Archive archive{path};
  std::int64_t intact = archive.ensure_body_condition(kModel, "elvina", "");

  void evaluated(long long i, double fitness, double distance, std::int64_t condition,
                 const std::string& sim = kSim) {
    archive.put_genome(genome_of(i));
    archive.put_evaluation({hash_of(i), condition, sim, numbers_of(fitness, distance)});
  }
};

TEST_F(ArchiveTest, GenomesAreInsertedOnceAndConflictsRefused) {
  const auto record = genome_of(1);
  const auto id = archive.put_genome(record);
  EXPECT_EQ(archive.put_genome(record), id);
  auto other = genome_of(2);
  other.hash = record.hash;
  EXPECT_EQ(error_of([&] { archive.put_genome(other); }).kind(), Kind::invalid_input);
  const StoredGenome stored = archive.genome(record.hash);
  EXPECT_EQ(stored.text, record.text);
  EXPECT_EQ(stored.length, 3);
  EXPECT_FALSE(stored.parent1.has_value());
  EXPECT_EQ(stored.created_at.size(), 24u);  // 2026-01-31T12:00:00.000Z
  EXPECT_EQ(archive.counts().genomes, 1);
}

TEST_F(ArchiveTest, EmptyGenomeIsValid) {
  GenomeRecord empty{hash_of(9), "", 0, std::nullopt, std::nullopt, std::nullopt};
  archive.put_genome(empty);
  EXPECT_EQ(archive.genome(hash_of(9)).length, 0);
}

TEST_F(ArchiveTest, BadGenomeRecordsAreRefused) {
  auto bad_hash = genome_of(1);
  bad_hash.hash = "ABC";
  auto bad_length = genome_of(1);
  bad_length.length = 4;
  auto bad_text = genome_of(1);
  bad_text.text = "1, 2, 3\n";
  bad_text.length = 1;
  auto bad_parent = genome_of(1);
  bad_parent.parent1 = "xyz";
  for (const auto& record : {bad_hash, bad_length, bad_text, bad_parent}) {
    const StorageError e = error_of([&] { archive.put_genome(record); });
    EXPECT_EQ(e.kind(), Kind::invalid_input);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  EXPECT_EQ(archive.counts().genomes, 0);
}

TEST_F(ArchiveTest, EvaluationsUpsertPerTriple) {
  evaluated(1, 5.0, 0.5, intact);
  archive.put_evaluation({hash_of(1), intact, kSim, numbers_of(6.0, 0.6)});
  archive.put_evaluation({hash_of(1), intact, "other-sim", numbers_of(1.0, 0.1)});
  const auto evaluations = archive.evaluations(hash_of(1));
  ASSERT_EQ(evaluations.size(), 2u);
  EXPECT_EQ(archive.counts().evaluations, 2);
  for (const auto& e : evaluations) {
    EXPECT_EQ(e.body_condition.id, intact);
    EXPECT_EQ(e.body_condition.model_name, "elvina");
    if (e.sim_version == kSim) {
      EXPECT_EQ(e.numbers, numbers_of(6.0, 0.6));
    }
  }
  EXPECT_EQ(error_of([&] { archive.put_evaluation({hash_of(77), intact, kSim, numbers_of(1)}); }).kind(),
            Kind::not_found);
  EXPECT_EQ(error_of([&] { archive.put_evaluation({hash_of(1), 999, kSim, numbers_of(1)}); }).kind(),
            Kind::not_found);
  auto nan = numbers_of(std::nan(""));
  EXPECT_EQ(error_of([&] { archive.put_evaluation({hash_of(1), intact, kSim, nan}); }).kind(),
            Kind::invalid_input);
}

TEST_F(ArchiveTest, BestByFitnessAndByDistanceWithTiesByAge) {
  const auto locked = archive.ensure_body_condition(kModel, "elvina", "knee_l:locked@120");
  evaluated(1, 3.0, 0.9, intact);
  evaluated(2, 7.0, 0.1, intact);
  evaluated(3, 7.0, 0.5, intact);  // ties genome 2 on fitness: genome 2 is older
  evaluated(4, 1.0, 0.3, intact);
  evaluated(5, 99.0, 9.0, locked);  // another body condition
  const auto by_fitness = archive.best({intact, RankBy::fitness, 3, std::nullopt});
  ASSERT_EQ(by_fitness.size(), 3u);
  EXPECT_EQ(by_fitness[0].genome.hash, hash_of(2));
  EXPECT_EQ(by_fitness[1].genome.hash, hash_of(3));
  EXPECT_EQ(by_fitness[2].genome.hash, hash_of(1));
  EXPECT_EQ(by_fitness[0].evaluation.numbers.fitness, 7.0);
  EXPECT_EQ(by_fitness[0].evaluation.body_condition.id, intact);
  EXPECT_EQ(by_fitness[0].genome.text, genome_of(2).text);

  const auto by_distance = archive.best({intact, RankBy::distance, 10, kSim});
  ASSERT_EQ(by_distance.size(), 4u);
  EXPECT_EQ(by_distance[0].genome.hash, hash_of(1));
  EXPECT_EQ(by_distance[3].genome.hash, hash_of(2));

  EXPECT_EQ(archive.best({intact, RankBy::fitness, 10, "no-such-sim"}).size(), 0u);
  EXPECT_EQ(error_of([&] { archive.best({intact, RankBy::fitness, 0, std::nullopt}); }).kind(),
            Kind::invalid_input);
  EXPECT_EQ(error_of([&] { archive.best({12345, RankBy::fitness, 5, std::nullopt}); }).kind(),
            Kind::not_found);
}

TEST_F(ArchiveTest, GaitTablesAreArchivedAsTheirKindAndRankedApartFromPrograms) {
  evaluated(1, 3.0, 0.9, intact);
  const GenomeRecord gait{hash_of(50), "40: 112 123 96 101 144 144 101 96 123 112 128 128\n20: 1 2 3 4 5 6 7 8 9 10 11 12.5\n",
                          2, std::nullopt, std::nullopt, std::nullopt, GenomeKind::gait};
  archive.put_genome(gait);
  archive.put_evaluation({hash_of(50), intact, kSim, numbers_of(9.0, 2.0)});
  const auto programs = archive.best({intact, RankBy::fitness, 10, std::nullopt});
  ASSERT_EQ(programs.size(), 1u) << "a gait table is not a program the daemon could deploy";
  EXPECT_EQ(programs[0].genome.hash, hash_of(1));
  EXPECT_EQ(programs[0].genome.kind, GenomeKind::lgp);
  const auto tables = archive.best({intact, RankBy::distance, 10, std::nullopt, GenomeKind::gait});
  ASSERT_EQ(tables.size(), 1u);
  EXPECT_EQ(tables[0].genome.hash, hash_of(50));
  EXPECT_EQ(tables[0].genome.kind, GenomeKind::gait);
  EXPECT_EQ(tables[0].genome.text, gait.text);
  EXPECT_EQ(archive.genome(hash_of(50)).length, 2);
  // each kind's text is checked as that kind's
  GenomeRecord program_as_gait = genome_of(2);
  program_as_gait.kind = GenomeKind::gait;
  GenomeRecord gait_as_program = gait;
  gait_as_program.hash = hash_of(51);
  gait_as_program.kind = GenomeKind::lgp;
  GenomeRecord short_posture = gait;
  short_posture.hash = hash_of(52);
  short_posture.text = "40: 1 2 3\n";
  short_posture.length = 1;
  for (const auto& record : {program_as_gait, gait_as_program, short_posture}) {
    EXPECT_EQ(error_of([&] { archive.put_genome(record); }).kind(), Kind::invalid_input) << record.text;
  }
  EXPECT_EQ(genome_kind_from_string("gait"), GenomeKind::gait);
  EXPECT_EQ(genome_kind_from_string("lgp"), GenomeKind::lgp);
  EXPECT_FALSE(genome_kind_from_string("LGP").has_value());
}

TEST_F(ArchiveTest, BestMergesSimulatorVersionsOrFiltersOne) {
  evaluated(1, 3.0, 0.0, intact, "sim-a");
  evaluated(2, 5.0, 0.0, intact, "sim-b");
  evaluated(3, 4.0, 0.0, intact, "sim-c");
  archive.put_evaluation({hash_of(1), intact, "sim-b", numbers_of(6.0)});
  const auto all = archive.best({intact, RankBy::fitness, 3, std::nullopt});
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[0].evaluation.sim_version, "sim-b");
  EXPECT_EQ(all[0].genome.hash, hash_of(1));
  EXPECT_EQ(all[1].genome.hash, hash_of(2));
  EXPECT_EQ(all[2].genome.hash, hash_of(3));
  const auto only_a = archive.best({intact, RankBy::fitness, 3, "sim-a"});
  ASSERT_EQ(only_a.size(), 1u);
  EXPECT_EQ(only_a[0].evaluation.numbers.fitness, 3.0);
}

TEST_F(ArchiveTest, BestWalksAnIndexWithoutSorting) {
  testing::RawDb db(path);
  for (const char* column : {"fitness", "distance_m"}) {
    const std::string plan = db.joined(
        std::string("EXPLAIN QUERY PLAN SELECT g.id FROM evaluations e "
                    "JOIN genomes g ON g.id = e.genome_id WHERE e.body_condition_id = 1 AND "
                    "e.sim_version = 'x' ORDER BY e.") + column + " DESC, e.genome_id LIMIT 10", 3);
    EXPECT_NE(plan.find("INDEX evaluations_best_"), std::string::npos) << plan;
    EXPECT_EQ(plan.find("TEMP B-TREE"), std::string::npos) << plan;
  }
}

TEST_F(ArchiveTest, GenomeIdsAreHashesOrUniquePrefixesOfAtLeastEightHex) {
  // hash_of(i, salt) starts with the 8 hex digits of salt, so salt 0 genomes share them.
  for (int i = 1; i <= 3; ++i) archive.put_genome(genome_of(i));
  auto unique = genome_of(4, 3, 0xfeedbeef);
  archive.put_genome(unique);
  EXPECT_EQ(archive.genome(unique.hash).hash, unique.hash);
  EXPECT_EQ(archive.genome(unique.hash.substr(0, 8)).hash, unique.hash);
  EXPECT_EQ(archive.genome("FEEDBEEF").hash, unique.hash);  // hex case does not matter
  EXPECT_EQ(archive.genome(hash_of(2).substr(0, 20)).hash, hash_of(2));

  const StorageError ambiguous = error_of([&] { archive.genome("00000000"); });
  EXPECT_EQ(ambiguous.kind(), Kind::ambiguous);
  EXPECT_NE(std::string(ambiguous.what()).find("genome '00000000': ambiguous, matches 3 genomes"),
            std::string::npos)
      << ambiguous.what();
  const StorageError unknown = error_of([&] { archive.genome("abcd1234"); });
  EXPECT_EQ(unknown.kind(), Kind::not_found);
  EXPECT_NE(std::string(unknown.what()).find("genome 'abcd1234': no genome matches"), std::string::npos);
  for (const char* bad : {"feedbee", "feedbeeg", "", "feedbeef feedbeef"}) {
    EXPECT_EQ(error_of([&] { archive.genome(bad); }).kind(), Kind::invalid_input) << bad;
  }
  EXPECT_EQ(error_of([&] { archive.genome(unique.hash + "0"); }).kind(), Kind::invalid_input);
}

TEST_F(ArchiveTest, LineageIsBreadthFirstDeduplicatedAndMarksUnarchivedAncestors) {
  // Diamond: root <- a, root <- b, child(a, b); grandchild(child, missing).
  auto root = genome_of(1);
  auto a = genome_of(2);
  a.parent1 = root.hash;
  auto b = genome_of(3);
  b.parent1 = root.hash;
  b.parent2 = root.hash;
  auto child = genome_of(4);
  child.parent1 = a.hash;
  child.parent2 = b.hash;
  auto grandchild = genome_of(5);
  grandchild.parent1 = child.hash;
  grandchild.parent2 = hash_of(404);  // never archived
  for (const auto& g : {root, a, b, child, grandchild}) archive.put_genome(g);

  const Lineage lineage = archive.lineage(grandchild.hash);
  EXPECT_FALSE(lineage.truncated);
  ASSERT_EQ(lineage.ancestors.size(), 5u);
  const std::vector<std::pair<std::string, int>> expected = {
      {child.hash, 1}, {hash_of(404), 1}, {a.hash, 2}, {b.hash, 2}, {root.hash, 3}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(lineage.ancestors[i].hash, expected[i].first) << i;
    EXPECT_EQ(lineage.ancestors[i].depth, expected[i].second) << i;
  }
  EXPECT_FALSE(lineage.ancestors[1].genome.has_value());
  EXPECT_TRUE(lineage.ancestors[4].genome.has_value());

  const Lineage bounded = archive.lineage(grandchild.hash, 2);
  EXPECT_EQ(bounded.ancestors.size(), 2u);
  EXPECT_TRUE(bounded.truncated);
  EXPECT_TRUE(archive.lineage(root.hash).ancestors.empty());

  evaluated(6, 2.0, 0.2, intact);
  const GenomeDetail detail = archive.genome_detail(hash_of(6).substr(0, 30));
  EXPECT_EQ(detail.genome.hash, hash_of(6));
  EXPECT_EQ(detail.evaluations.size(), 1u);
  EXPECT_TRUE(detail.lineage.ancestors.empty());
}

TEST_F(ArchiveTest, RunsStartEndAndKeepTheirStatistics) {
  const auto first = archive.start_run({RunKind::evolve, R"({"population":800})", intact,
                                        std::numeric_limits<std::uint64_t>::max()});
  const auto second = archive.start_run({RunKind::recover, "{}", std::nullopt, 42});
  storage::Run run = archive.run(first);
  EXPECT_EQ(run.status, RunStatus::running);
  EXPECT_EQ(run.kind, RunKind::evolve);
  EXPECT_EQ(run.seed, std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(run.pid, ::getpid());
  EXPECT_FALSE(run.ended_at.has_value());

  const RunStatsRow rows[] = {{0, 1.0, 1.0, 20.0, 0.1, 4}, {1, 2.0, 2.0, 21.5, 0.2, 8}};
  archive.put_run_stats(first, rows);
  const RunStatsRow replaced[] = {{1, 3.0, 3.0, 22.0, 0.3, 8}};
  archive.put_run_stats(first, replaced);
  const auto stats = archive.run_stats(first);
  ASSERT_EQ(stats.size(), 2u);
  EXPECT_EQ(stats[0], rows[0]);
  EXPECT_EQ(stats[1], replaced[0]);

  archive.put_genome(genome_of(1));
  archive.end_run(first, RunStatus::finished, hash_of(1));
  run = archive.run(first);
  EXPECT_EQ(run.status, RunStatus::finished);
  EXPECT_EQ(run.best_genome_hash, hash_of(1));
  EXPECT_TRUE(run.ended_at.has_value());
  EXPECT_EQ(error_of([&] { archive.end_run(first, RunStatus::stopped); }).kind(), Kind::invalid_input);
  EXPECT_EQ(error_of([&] { archive.end_run(second, RunStatus::running); }).kind(), Kind::invalid_input);
  EXPECT_EQ(error_of([&] { archive.end_run(second, RunStatus::stopped, hash_of(2)); }).kind(),
            Kind::not_found);
  archive.set_run_best(second, hash_of(1));
  archive.end_run(second, RunStatus::stopped);
  EXPECT_EQ(archive.run(second).best_genome_hash, hash_of(1));

  const auto runs = archive.runs();
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].id, second);  // newest first
  EXPECT_EQ(error_of([&] { archive.run(999); }).kind(), Kind::not_found);
  EXPECT_EQ(error_of([&] { archive.run_stats(999); }).kind(), Kind::not_found);
  EXPECT_EQ(error_of([&] { archive.start_run({RunKind::evolve, "{not json", std::nullopt, 1}); }).kind(),
            Kind::invalid_input);
  const RunStatsRow negative[] = {{-1, 0, 0, 0, 0, 0}};
  EXPECT_EQ(error_of([&] { archive.put_run_stats(second, negative); }).kind(), Kind::invalid_input);
}

TEST_F(ArchiveTest, NearestBodyConditionRanksSameJointsFirst) {
  const auto exact = archive.ensure_body_condition(kModel, "elvina", "knee_l:locked@120;ankle_r:weak@0.4");
  const auto same_joints = archive.ensure_body_condition(kModel, "elvina", "ankle_r:limp;knee_l:locked@90");
  const auto one_joint = archive.ensure_body_condition(kModel, "elvina", "knee_l:locked@120");
  const auto unevaluated = archive.ensure_body_condition(kModel, "elvina", "knee_l:locked@121;ankle_r:weak@0.4");
  const auto other_model = archive.ensure_body_condition("other", "x", "knee_l:locked@120;ankle_r:weak@0.4");
  int i = 0;
  for (const auto condition : {intact, exact, same_joints, one_joint, other_model}) evaluated(++i, 1.0, 0.0, condition);
  (void)unevaluated;

  const auto ranked = archive.nearest_body_conditions(kModel, "knee_l:locked@120;ankle_r:weak@0.4", 10);
  ASSERT_EQ(ranked.size(), 4u);
  EXPECT_EQ(ranked[0].condition.id, exact);
  EXPECT_TRUE(ranked[0].exact);
  EXPECT_EQ(ranked[1].condition.id, same_joints);
  EXPECT_TRUE(ranked[1].same_targets);
  EXPECT_EQ(ranked[2].condition.id, one_joint);
  EXPECT_EQ(ranked[3].condition.id, intact);

  const auto near_unknown = archive.nearest_body_conditions(kModel, "ankle_r:weak@0.3", 1);
  ASSERT_EQ(near_unknown.size(), 1u);
  EXPECT_EQ(near_unknown[0].condition.id, exact);  // the only one sharing ankle_r *and* weak
  EXPECT_EQ(near_unknown[0].shared_targets, 1);
  EXPECT_EQ(near_unknown[0].shared_kinds, 1);
  EXPECT_TRUE(archive.nearest_body_conditions("nobody", "", 3).empty());
  EXPECT_EQ(error_of([&] { archive.nearest_body_conditions(kModel, "knee_l", 3); }).kind(), Kind::invalid_input);
  EXPECT_EQ(archive.find_body_condition(kModel, "knee_l:locked@120")->id, one_joint);
  EXPECT_FALSE(archive.find_body_condition(kModel, "knee_l:locked@1").has_value());
  EXPECT_EQ(archive.ensure_body_condition(kModel, "elvina", "knee_l:locked@120"), one_joint);
  EXPECT_EQ(error_of([&] { archive.ensure_body_condition(kModel, "elvina", "knee_l@3"); }).kind(),
            Kind::invalid_input);
}

TEST_F(ArchiveTest, ConditionEvaluationsWriteConditionsAndRowsInOneTransaction) {
  const std::vector<GenomeRecord> genomes = {genome_of(1), genome_of(2)};
  std::vector<ConditionEvaluation> rows = {
      {kModel, "elvina", "knee_l:limp", hash_of(1), kSim, numbers_of(1.0, 0.5)},
      {kModel, "elvina", "knee_l:locked@96", hash_of(2), kSim, numbers_of(2.0, 0.7)},
      {kModel, "elvina", "", hash_of(2), kSim, numbers_of(3.0, 0.9)}};
  ImportSummary written = archive.write_condition_evaluations(genomes, rows);
  EXPECT_EQ(written.genomes_added, 2);
  EXPECT_EQ(written.evaluations_written, 3);
  ASSERT_TRUE(archive.find_body_condition(kModel, "knee_l:limp"));
  const auto locked = archive.find_body_condition(kModel, "knee_l:locked@96");
  ASSERT_TRUE(locked);
  const auto best = archive.best({locked->id, RankBy::distance, 10, std::string(kSim)});
  ASSERT_EQ(best.size(), 1u);
  EXPECT_EQ(best[0].genome.hash, hash_of(2));
  EXPECT_EQ(best[0].evaluation.numbers, numbers_of(2.0, 0.7));
  const ArchiveCounts before = archive.counts();

  // again: nothing changes
  written = archive.write_condition_evaluations(genomes, rows);
  EXPECT_EQ(written.genomes_added, 0);
  EXPECT_EQ(written.evaluations_written, 0);
  EXPECT_EQ(archive.counts().evaluations, before.evaluations);
  EXPECT_EQ(archive.counts().body_conditions, before.body_conditions);

  // one bad row (a genome not archived) refuses all, a new condition included
  rows.push_back({kModel, "elvina", "knee_r:limp", hash_of(3), kSim, numbers_of(1.0)});
  rows[0].numbers.fitness = 9.0;
  EXPECT_EQ(error_of([&] { archive.write_condition_evaluations(genomes, rows); }).kind(), Kind::not_found);
  EXPECT_FALSE(archive.find_body_condition(kModel, "knee_r:limp"));
  const auto limp = archive.find_body_condition(kModel, "knee_l:limp");
  EXPECT_EQ(archive.best({limp->id, RankBy::fitness, 10, std::string(kSim)}).at(0).evaluation.numbers.fitness, 1.0);
  // and a malformed fault string is refused before anything is written
  rows.back() = {kModel, "elvina", "knee_r:", hash_of(1), kSim, numbers_of(1.0)};
  EXPECT_EQ(error_of([&] { archive.write_condition_evaluations(genomes, rows); }).kind(), Kind::invalid_input);
  EXPECT_EQ(archive.counts().body_conditions, before.body_conditions);
}

TEST_F(ArchiveTest, DeploymentsAndFaultEvents) {
  archive.put_genome(genome_of(1));
  const auto deployment = archive.record_deployment(
      {hash_of(1), "fault knee_l:locked@120: best archived genome", intact, 1.5, 4.0, std::nullopt});
  const auto deployments = archive.deployments();
  ASSERT_EQ(deployments.size(), 1u);
  EXPECT_EQ(deployments[0].id, deployment);
  EXPECT_EQ(deployments[0].genome_hash, hash_of(1));
  EXPECT_EQ(deployments[0].fitness_after, 4.0);
  EXPECT_EQ(error_of([&] { archive.record_deployment({hash_of(2), "why", std::nullopt, {}, {}, {}}); }).kind(),
            Kind::not_found);
  EXPECT_EQ(error_of([&] { archive.record_deployment({hash_of(1), "", std::nullopt, {}, {}, {}}); }).kind(),
            Kind::invalid_input);

  const auto fault = archive.record_fault_event({"knee_l", "locked", R"({"angle_units":120})", "detected",
                                                 0.93, R"({"error_units":[30,31]})", "2026-01-01T10:00:00.000Z"});
  archive.record_fault_event({"imu", "sensor_dead", "{}", "injected", std::nullopt, std::nullopt, std::nullopt});
  EXPECT_EQ(archive.fault_events(true).size(), 2u);
  EXPECT_EQ(error_of([&] { archive.clear_fault_event(fault, "2025-01-01T00:00:00Z"); }).kind(),
            Kind::invalid_input);  // before it happened
  archive.clear_fault_event(fault, "2026-01-01T10:05:00.000Z");
  EXPECT_EQ(error_of([&] { archive.clear_fault_event(fault); }).kind(), Kind::invalid_input);
  EXPECT_EQ(error_of([&] { archive.clear_fault_event(999); }).kind(), Kind::not_found);
  const auto active = archive.fault_events(true);
  ASSERT_EQ(active.size(), 1u);
  EXPECT_EQ(active[0].joint_or_sensor, "imu");
  const auto all = archive.fault_events(false);
  ASSERT_EQ(all.size(), 2u);
  const auto& cleared = all[0].id == fault ? all[0] : all[1];
  EXPECT_EQ(cleared.cleared_at, "2026-01-01T10:05:00.000Z");
  EXPECT_EQ(cleared.confidence, 0.93);
  for (const NewFaultEvent& bad : std::vector<NewFaultEvent>{
           {"knee_l", "melted", "{}", "detected", {}, {}, {}},
           {"knee_l", "limp", "{", "detected", {}, {}, {}},
           {"knee_l", "limp", "{}", "guessed", {}, {}, {}},
           {"knee_l", "limp", "{}", "detected", 1.5, {}, {}},
           {"", "limp", "{}", "detected", {}, {}, {}},
           {"knee_l", "limp", "{}", "detected", {}, {}, "yesterday"}}) {
    EXPECT_EQ(error_of([&] { archive.record_fault_event(bad); }).kind(), Kind::invalid_input) << bad.kind;
  }
  EXPECT_EQ(archive.check(), "ok");
  EXPECT_EQ(archive.check(false), "ok");
}

TEST_F(ArchiveTest, ReadOnlyArchiveRefusesWritesButAnswersQueries) {
  evaluated(1, 1.0, 0.1, intact);
  Archive::Options options;
  options.mode = Archive::Mode::read_only;
  Archive reader(path, options);
  EXPECT_EQ(reader.genome(hash_of(1)).hash, hash_of(1));
  const StorageError e = error_of([&] { reader.put_genome(genome_of(2)); });
  EXPECT_EQ(e.kind(), Kind::read_only);
  EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  EXPECT_NE(std::string(e.what()).find("read-only"), std::string::npos);
}

TEST_F(ArchiveTest, AForkChildMayNotUseTheParentsArchiveButMayOpenItsOwn) {
  archive.put_genome(genome_of(1));
  test_support::ChildGuard child([&] {
    int code = 0;
    try {
      archive.genome(hash_of(1));
      code = 1;  // should have thrown
    } catch (const StorageError& e) {
      if (e.kind() != Kind::forked || std::string(e.what()).find("fork") == std::string::npos) code = 2;
    }
    try {
      Archive own(path);
      if (own.genome(hash_of(1)).hash != hash_of(1)) code = 3;
      own.put_genome(genome_of(2));
    } catch (...) {
      code = 4;
    }
    return code;
  });
  const auto status = child.wait(std::chrono::seconds(60));
  ASSERT_TRUE(status) << "the child hangs";
  ASSERT_TRUE(WIFEXITED(*status));
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  EXPECT_EQ(archive.genome(hash_of(2)).hash, hash_of(2));  // the parent's archive still works
}

TEST(ArchivePath, DefaultPathFollowsXdgThenHomeThenCurrentDirectory) {
  const char* xdg = std::getenv("XDG_DATA_HOME");
  const char* home = std::getenv("HOME");
  const std::string saved_xdg = xdg ? xdg : "", saved_home = home ? home : "";
  ::setenv("XDG_DATA_HOME", "/data", 1);
  ::setenv("HOME", "/home/u", 1);
  EXPECT_EQ(default_archive_path(), "/data/regait/archive.db");
  ::setenv("XDG_DATA_HOME", "", 1);
  EXPECT_EQ(default_archive_path(), "/home/u/.local/share/regait/archive.db");
  ::unsetenv("XDG_DATA_HOME");
  ::unsetenv("HOME");
  EXPECT_EQ(default_archive_path(), "./regait.db");
  if (xdg) ::setenv("XDG_DATA_HOME", saved_xdg.c_str(), 1);
  if (home) ::setenv("HOME", saved_home.c_str(), 1);
}

TEST(ArchivePath, CreatesParentDirectoriesOnlyWhenAsked) {
  TempDir dir;
  const std::string nested = dir.file("a/b/archive.db");
  EXPECT_EQ(error_of([&] { Archive archive(nested); }).kind(), Kind::cannot_open);
  Archive::Options options;
  options.create_directories = true;
  Archive archive(nested, options);
  EXPECT_EQ(archive.counts().genomes, 0);
}

}  // namespace
}  // namespace regait::storage
