// The repertoire's rules with stub outcomes, no simulation: the nearest condition (every
// diagnosed fault, nothing else, parameters close), the damaged-body ranking of what it
// keeps, what is known of other genomes; and its loading from a real archive file.
#include "daemon/repertoire.hpp"

#include "daemon/fall_trials.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "models/fault_set.hpp"
#include "models/faults.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"
#include "tests/daemon/walk_harness.hpp"

namespace {

using namespace regait;
using daemon::Repertoire;

evolution::Outcome walks(double m) {
  evolution::Outcome o;
  o.distance_m = m;
  o.fitness = m;
  o.survived_ticks = 2500;
  return o;
}
evolution::Outcome falls(double m) {
  evolution::Outcome o = walks(m);
  o.fell = true;
  o.survived_ticks = 900;
  return o;
}

evolution::Genome genome(int k) {
  return evolution::parse_genome(std::to_string(k % 26) + ", 1, 1, " + std::to_string(12 + k % 12) + ",\n");
}

Repertoire make() {
  return Repertoire(sim::run_preset("default").evaluation, sim::joint_layout(*daemon_test::elvina()));
}

models::FaultSet faults(const std::string& spec) { return models::FaultSet::parse(spec); }

TEST(Repertoire, TheNearestConditionHasEveryDiagnosedFaultAndNoOther) {
  Repertoire r = make();
  r.add("knee_l:locked@90", genome(1), walks(0.5));
  r.add("knee_l:locked@110", genome(2), walks(0.6));
  r.add("knee_l:limp", genome(3), walks(0.7));
  r.add("knee_l:locked@100;hip_roll_r:weak@0.5", genome(4), walks(0.8));
  ASSERT_EQ(r.size(), 4u);

  const auto at = [&](const std::string& spec) -> std::string {
    const auto m = r.nearest(faults(spec));
    return m ? m->entry->condition : "none";
  };
  EXPECT_EQ(at("knee_l:locked@93"), "knee_l:locked@90");
  EXPECT_EQ(at("knee_l:locked@104"), "knee_l:locked@110");
  EXPECT_EQ(at("knee_l:limp"), "knee_l:limp") << "exact";
  EXPECT_EQ(at("knee_l:weak@0.3"), "none") << "another kind is another body";
  EXPECT_EQ(at("knee_r:locked@100"), "none") << "another joint";
  EXPECT_EQ(at("knee_l:locked@100;hip_roll_r:weak@0.6"), "knee_l:locked@100;hip_roll_r:weak@0.5");
  EXPECT_EQ(at("hip_roll_r:weak@0.5"), "none") << "an entry with a fault more is not the body";
  EXPECT_EQ(at("knee_l:locked@140"), "none") << "parameters too far (0.21 > 0.15)";
  EXPECT_EQ(at(""), "none");
  const auto m = r.nearest(faults("knee_l:locked@93"));
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->similarity.param_distance, 3.0 / 93.0, 1e-9);
  EXPECT_EQ(m->entry->controller->hash, evolution::content_hash(genome(1)));
}

TEST(Repertoire, KeepsForEachConditionTheGenomeThatServesThatBodyBest) {
  Repertoire r = make();
  EXPECT_TRUE(r.add("knee_l:locked@100", genome(1), walks(0.30)));
  EXPECT_FALSE(r.add("knee_l:locked@100", genome(2), falls(0.90))) << "a faller never above a walker";
  EXPECT_FALSE(r.add("knee_l:locked@100", genome(3), walks(0.05))) << "a stander never above a walker";
  EXPECT_FALSE(r.add("knee_l:locked@100", genome(4), walks(0.30))) << "a tie keeps the entry";
  EXPECT_TRUE(r.add("knee_l:locked@100", genome(5), walks(0.31)));
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r.entries()[0].controller->hash, evolution::content_hash(genome(5)));
  EXPECT_DOUBLE_EQ(r.entries()[0].outcome.distance_m, 0.31);
  // everything added is known, entries or not; the intact body is never an entry
  EXPECT_TRUE(r.known(evolution::content_hash(genome(2)), "knee_l:locked@100")->fell);
  EXPECT_FALSE(r.known(evolution::content_hash(genome(2)), "knee_l:locked@90"));
  EXPECT_FALSE(r.add("", genome(6), walks(1.0)));
  EXPECT_EQ(r.size(), 1u);
  EXPECT_DOUBLE_EQ(r.known(evolution::content_hash(genome(6)), "")->distance_m, 1.0);
  // the entry's own genome evaluated again: its outcome is updated, it stays
  EXPECT_FALSE(r.add("knee_l:locked@100", genome(5), walks(0.25)));
  EXPECT_DOUBLE_EQ(r.entries()[0].outcome.distance_m, 0.25);
}

// The walkers tried on the robot after falls no diagnosis explains (daemon/fall_trials.hpp):
// each of the repertoire's genomes once, those that serve the most conditions first, not
// the one running, at most `max`.
TEST(Repertoire, FallTrialCandidatesAreItsWalkersMostConditionsFirst) {
  Repertoire r = make();
  r.add("knee_l:locked@90", genome(1), walks(0.5));
  r.add("knee_l:limp", genome(2), walks(0.5));
  r.add("knee_r:limp", genome(2), walks(0.5));
  r.add("hip_roll_l:limp", genome(3), walks(0.5));
  r.add("hip_roll_r:limp", genome(3), walks(0.5));
  r.add("ankle_roll_l:limp", genome(3), walks(0.5));
  r.add("ankle_roll_r:limp", genome(4), walks(0.5));
  const auto hash = [](int k) { return evolution::content_hash(genome(k)); };
  const auto candidates = daemon::fall_trial_candidates(r, hash(4), 10);
  ASSERT_EQ(candidates.size(), 3u) << "the running genome is not tried";
  EXPECT_EQ(candidates[0].controller->hash, hash(3));
  EXPECT_EQ(candidates[0].conditions, 3);
  EXPECT_EQ(candidates[1].controller->hash, hash(2));
  EXPECT_EQ(candidates[2].controller->hash, hash(1));
  EXPECT_EQ(daemon::fall_trial_candidates(r, hash(4), 2).size(), 2u);
}

// The corrections walked in the same trials: for each of the probe ranking's first joints
// and directions, 3u, 2u and u of its nearest size u, within max_units (the stance of an
// ankle roll 20 units off ranks 6-9 units on the right joint and direction first).
TEST(Repertoire, FallTrialCorrectionsAreTheRankingsJointsAndDirectionsAtThreeSizes) {
  using daemon::OffsetHypothesis;
  const std::vector<OffsetHypothesis> nearest = {{5, -6}, {5, -4}, {9, -7}, {9, -8}, {9, 12}, {2, 20}};
  const auto pairs = [](const std::vector<OffsetHypothesis>& hs) {
    std::vector<std::pair<int, int>> out;
    for (const auto& h : hs) out.emplace_back(h.joint, h.units);
    return out;
  };
  EXPECT_EQ(pairs(daemon::correction_candidates(nearest, 2, 32)),
            (std::vector<std::pair<int, int>>{{5, -18}, {5, -12}, {5, -6}, {9, -21}, {9, -14}, {9, -7}}));
  EXPECT_EQ(pairs(daemon::correction_candidates(nearest, 4, 32)).size(), 6u + 2u + 1u)
      << "joint 9 upwards: 24 and 12 (36 is beyond max_units); joint 2: 20";
  EXPECT_TRUE(daemon::correction_candidates(nearest, 0, 32).empty());
  EXPECT_TRUE(daemon::correction_candidates({}, 3, 32).empty());
}

TEST(Repertoire, LoadsTheArchivesConditionsAndWhatTheWalkerDoesOnThem) {
  const auto dir = std::filesystem::temp_directory_path() / ("regait-repertoire-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto model = daemon_test::elvina();
  const std::string model_hash = models::content_hash(*model);
  const std::string version = "test-sim-1";
  {
    storage::Archive archive((dir / "archive.db").string());
    const auto put = [&](const std::string& condition, const evolution::Genome& g, const evolution::Outcome& o,
                         const std::string& sim_version) {
      storage::GenomeRecord record;
      record.hash = evolution::content_hash(g);
      record.text = evolution::to_text(g);
      record.length = static_cast<int>(g.size());
      archive.put_genome(record);
      const auto id = archive.ensure_body_condition(model_hash, model->name, condition);
      archive.put_evaluation({record.hash, id, sim_version, daemon::to_numbers(o)});
    };
    put("knee_l:locked@100", genome(1), walks(0.4), version);
    put("knee_l:locked@100", genome(2), falls(0.9), version);  // fitter, but it falls
    put("knee_l:locked@100", genome(7), walks(0.1), version);  // the walker: stands there
    put("hip_roll_r:limp", genome(3), walks(0.5), version);
    put("hip_roll_r:limp", genome(4), walks(0.8), "another-sim");  // not comparable: left out
    put("", genome(7), walks(1.0), version);
  }
  storage::Archive::Options read_only;
  read_only.mode = storage::Archive::Mode::read_only;
  const storage::Archive archive((dir / "archive.db").string(), read_only);
  Repertoire r = make();
  r.load(archive, model_hash, version);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r.nearest(faults("knee_l:locked@98"))->entry->controller->hash, evolution::content_hash(genome(1)));
  EXPECT_EQ(r.nearest(faults("hip_roll_r:limp"))->entry->controller->hash, evolution::content_hash(genome(3)));
  Repertoire fresh = make();
  fresh.remember(archive, evolution::content_hash(genome(7)), version);
  EXPECT_EQ(fresh.size(), 0u) << "remember() adds no entries";
  EXPECT_DOUBLE_EQ(fresh.known(evolution::content_hash(genome(7)), "knee_l:locked@100")->distance_m, 0.1);
  EXPECT_DOUBLE_EQ(fresh.known(evolution::content_hash(genome(7)), "")->distance_m, 1.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
