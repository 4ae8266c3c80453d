// `regait repertoire build|list|add|export|import` end to end through the binary: real
// archives in a scratch directory, real evolution children, a build killed half-way.
#include <gtest/gtest.h>
#include <signal.h>

#include <nlohmann/json.hpp>
#include <string>

#include "cli_test_util.hpp"
#include "tests/common/deadline.hpp"

namespace {

using namespace cli_test;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr const char* kTwo = "knee_l:limp\nankle_roll_r:weak@0.3\n";

fs::path write_file(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string tiny_build(const fs::path& dir, const std::string& conditions, const std::string& minutes = "0.05") {
  return "repertoire build --conditions " + conditions + " --minutes-per-condition " + minutes +
         " --population 16 --threads 2 --archive " + (dir / "a.db").string() + " --out " + (dir / "runs").string();
}

TEST(RepertoireCli, EverySubcommandHasHelpAndBadUsageExitsTwo) {
  for (const char* sub : {"build", "list", "add", "export", "import"}) {
    const Result r = regait(std::string("repertoire ") + sub + " --help");
    EXPECT_EQ(r.status, 0) << sub << r.err;
    EXPECT_NE(r.out.find(std::string("usage: regait repertoire ") + sub), std::string::npos) << r.out;
  }
  EXPECT_NE(regait("repertoire build --help").out.find("--minutes-per-condition"), std::string::npos);
  EXPECT_EQ(regait("repertoire --help").status, 0);
  Result r = regait("repertoire rebuild");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown subcommand 'rebuild'"), std::string::npos) << r.err;
  r = regait("repertoire build --only knee_l:limp --conditions x.txt");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--conditions or --only, not both"), std::string::npos) << r.err;
  r = regait("repertoire build --dry-run --only 'knee_l:limp;knee_q:limp'");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--only: fault 'knee_q:limp': unknown joint"), std::string::npos) << r.err;
  const fs::path never = scratch("rep-usage") / "a.db";
  r = regait("repertoire import /no/such.json --archive " + never.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("repertoire '/no/such.json': cannot open it"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(never));
}

TEST(RepertoireCli, ConditionsFileErrorsNameFileAndLine) {
  const fs::path dir = scratch("rep-conditions");
  const fs::path bad = write_file(dir / "bad.txt", "# two conditions\n\nknee_l:limp\nknee_l:broken\n");
  Result r = regait("repertoire build --dry-run --conditions " + bad.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(bad.string() + ":4: fault 'knee_l:broken': unknown fault kind"), std::string::npos) << r.err;

  const fs::path joint = write_file(dir / "joint.txt", "knee_x:limp\n");
  r = regait("repertoire build --dry-run --conditions " + joint.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(joint.string() + ":1: fault 'knee_x:limp': unknown joint 'knee_x'"), std::string::npos) << r.err;

  const fs::path twice = write_file(dir / "twice.txt", "knee_l:locked@100\n  knee_l:locked@100.0  # again\n");
  r = regait("repertoire build --dry-run --conditions " + twice.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(twice.string() + ":2: condition 'knee_l:locked@100' is already on line 1"), std::string::npos)
      << r.err;

  const fs::path range = write_file(dir / "range.txt", "knee_l:weak@1.5\n");
  r = regait("repertoire build --dry-run --conditions " + range.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(range.string() + ":1: fault 'knee_l:weak@1.5'"), std::string::npos) << r.err;

  r = regait("repertoire build --dry-run --conditions " + (dir / "missing.txt").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("missing.txt: cannot open"), std::string::npos) << r.err;

  // a good file, comments and blanks ignored: the dry run lists both, nothing evolves
  const fs::path good = write_file(dir / "good.txt", std::string("# elvina\n\n") + kTwo);
  r = regait("repertoire build --dry-run --threads 2 --conditions " + good.string() + " --archive " +
             (dir / "never.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("knee_l:limp"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ankle_roll_r:weak@0.3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 conditions"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "never.db"));
}

// Built once, used by the tests below.
class RepertoireBuilt : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("rep-built"));
    const fs::path conditions = write_file(*dir_ / "two.txt", kTwo);
    first_ = new Result(regait(tiny_build(*dir_, conditions.string())));
  }
  static void TearDownTestSuite() {
    delete first_;
    delete dir_;
  }
  static std::string on_archive(const fs::path& db) { return " --archive " + db.string(); }
  static fs::path* dir_;
  static Result* first_;
};
fs::path* RepertoireBuilt::dir_ = nullptr;
Result* RepertoireBuilt::first_ = nullptr;

TEST_F(RepertoireBuilt, RecordsBothConditionsAndAResumedBuildSkipsThem) {
  ASSERT_EQ(first_->status, 0) << first_->err;
  EXPECT_EQ(count(first_->err, "repertoire 1/2 "), 1) << first_->err;
  EXPECT_EQ(count(first_->err, "repertoire 2/2 "), 1) << first_->err;
  EXPECT_NE(first_->err.find("(reference walker "), std::string::npos) << first_->err;
  EXPECT_NE(first_->out.find("2 conditions done (2 built now, 0 before)"), std::string::npos) << first_->out;

  const Result again = regait(tiny_build(*dir_, (*dir_ / "two.txt").string()));
  const Result* second_ = &again;
  ASSERT_EQ(second_->status, 0) << second_->err;
  EXPECT_NE(second_->err.find("2 of 2 conditions already done"), std::string::npos) << second_->err;
  EXPECT_EQ(count(second_->err, "repertoire 1/2 "), 0) << second_->err;
  EXPECT_NE(second_->out.find("(0 built now, 2 before)"), std::string::npos) << second_->out;

  const Result list = regait("repertoire list" + on_archive(*dir_ / "a.db"));
  ASSERT_EQ(list.status, 0) << list.err;
  EXPECT_NE(list.out.find("knee_l:limp"), std::string::npos) << list.out;
  EXPECT_NE(list.out.find("ankle_roll_r:weak@0.3"), std::string::npos) << list.out;
  EXPECT_EQ(count(list.out, "yes (0.05 min)"), 2) << list.out;

  // two evolution runs and two markers, all finished
  const Result runs = regait("archive runs --json" + on_archive(*dir_ / "a.db"));
  ASSERT_EQ(runs.status, 0) << runs.err;
  int markers = 0;
  for (const json& run : json::parse(runs.out)) {
    EXPECT_EQ(run["status"], "finished") << run.dump();
    if (run["config"].contains("repertoire")) {
      ++markers;
      EXPECT_EQ(run["config"]["repertoire"]["minutes"], 0.05);
      EXPECT_EQ(run["config"]["repertoire"]["entry"], run["best_genome"]);
    }
  }
  EXPECT_EQ(markers, 2);
}

TEST_F(RepertoireBuilt, ExportImportRoundTripsByteForByte) {
  ASSERT_EQ(first_->status, 0) << first_->err;
  const fs::path a = *dir_ / "a.json", b = *dir_ / "b.json", fresh = *dir_ / "fresh.db";
  Result r = regait("repertoire export --out " + a.string() + on_archive(*dir_ / "a.db"));
  ASSERT_EQ(r.status, 0) << r.err;
  const json file = json::parse(read(a));
  EXPECT_EQ(file["format"], "regait-repertoire");
  EXPECT_EQ(file["version"], 1);
  EXPECT_EQ(file["model"], "elvina");
  ASSERT_EQ(file["entries"].size(), 4u);  // per condition: the best and the reference
  EXPECT_EQ(file["entries"][0]["condition"], "ankle_roll_r:weak@0.3");
  EXPECT_EQ(file["entries"][0]["role"], "best");
  EXPECT_EQ(file["entries"][1]["role"], "reference");
  EXPECT_EQ(file["entries"][2]["condition"], "knee_l:limp");

  r = regait("repertoire import " + a.string() + on_archive(fresh));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("imported 4 entries for 2 conditions"), std::string::npos) << r.out;
  r = regait("repertoire export --out " + b.string() + on_archive(fresh));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read(a), read(b));

  r = regait("repertoire import " + a.string() + on_archive(fresh));  // again: nothing changes
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("0 new genomes, 0 evaluations written"), std::string::npos) << r.out;
  r = regait("repertoire export --out " + b.string() + on_archive(fresh));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read(a), read(b));
}

TEST_F(RepertoireBuilt, ImportRefusesAnotherModelOrATamperedGenomeAndChangesNothing) {
  ASSERT_EQ(first_->status, 0) << first_->err;
  const fs::path good = *dir_ / "good.json", target = *dir_ / "target.db";
  ASSERT_EQ(regait("repertoire export --out " + good.string() + on_archive(*dir_ / "a.db")).status, 0);
  // the target holds something already: the first condition's entries only
  json part = json::parse(read(good));
  const json all = part["entries"];
  part["entries"] = json::array({all[0], all[1]});
  const fs::path half = write_file(*dir_ / "half.json", part.dump(2));
  ASSERT_EQ(regait("repertoire import " + half.string() + on_archive(target)).status, 0);
  const auto snapshot = [&] {
    const Result e = regait("repertoire export --out " + (*dir_ / "snap.json").string() + on_archive(target));
    const Result l = regait("repertoire list" + on_archive(target));
    const Result c = regait("archive best --faults knee_l:limp --json" + on_archive(target));
    return read(*dir_ / "snap.json") + l.out + c.out;
  };
  const std::string before = snapshot();

  json other = json::parse(read(good));
  const std::string hash = other["model_hash"];
  other["model_hash"] = std::string(64, 'a');
  const fs::path wrong_model = write_file(*dir_ / "wrong-model.json", other.dump(2));
  Result r = regait("repertoire import " + wrong_model.string() + on_archive(target));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(std::string(64, 'a')), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(hash), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("wrong-model.json"), std::string::npos) << r.err;

  json tampered = json::parse(read(good));
  // one valid instruction more: a genome that parses, but not the one the hash names
  tampered["entries"][2]["genome"] = tampered["entries"][2]["genome"].get<std::string>() + "0, 1, 1, 12,\n";
  const fs::path bad_genome = write_file(*dir_ / "tampered.json", tampered.dump(2));
  r = regait("repertoire import " + bad_genome.string() + on_archive(target));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("does not match its genome's text"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("entries[2]"), std::string::npos) << r.err;

  json version = json::parse(read(good));
  version["version"] = 2;
  r = regait("repertoire import " + write_file(*dir_ / "v2.json", version.dump()).string() + on_archive(target));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("version 2 is not supported"), std::string::npos) << r.err;

  EXPECT_EQ(snapshot(), before);
}

TEST_F(RepertoireBuilt, AnotherSimulatorsFileIsReevaluatedAnotherEvaluationRefused) {
  ASSERT_EQ(first_->status, 0) << first_->err;
  const fs::path good = *dir_ / "sim.json";
  ASSERT_EQ(regait("repertoire export --out " + good.string() + on_archive(*dir_ / "a.db")).status, 0);
  json other = json::parse(read(good));
  const std::string ours = other["sim_version"];
  other["sim_version"] = "regait-0.0.1/ode-0.15";
  for (json& e : other["entries"]) e["outcome"]["distance_m"] = 9.0;  // stale numbers
  const fs::path old_sim = write_file(*dir_ / "old-sim.json", other.dump(2));
  Result r = regait("repertoire import " + old_sim.string() + on_archive(*dir_ / "resim.db"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("of simulator regait-0.0.1/ode-0.15, this one is " + ours + ": re-evaluated"),
            std::string::npos)
      << r.out;
  // the fresh outcomes are this simulator's, the same numbers as the original file's
  r = regait("repertoire export --out " + (*dir_ / "resim.json").string() + on_archive(*dir_ / "resim.db"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read(*dir_ / "resim.json"), read(good));

  json evaluation = json::parse(read(good));
  evaluation["evaluation"]["ticks"] = 250;
  const fs::path short_eval = write_file(*dir_ / "short.json", evaluation.dump(2));
  r = regait("repertoire import " + short_eval.string() + on_archive(*dir_ / "short.db"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("evaluation configuration differs from this regait's at 'ticks'"), std::string::npos)
      << r.err;
}

TEST(RepertoireCli, ABuildKilledMidConditionResumesAndFinishesTheRest) {
  const fs::path dir = scratch("rep-killed");
  const fs::path conditions = write_file(dir / "two.txt", kTwo);
  isolate_default_archive();
  std::vector<std::string> argv = {REGAIT_BINARY};
  {
    std::istringstream words(tiny_build(dir, conditions.string(), "0.3"));
    for (std::string w; words >> w;) argv.push_back(w);
  }
  {
    test_support::ChildGuard build({argv, {}, test_support::Output::pipe(), test_support::Output::pipe()});
    // the second condition's evolution has started
    ASSERT_TRUE(test_support::wait_until(
        [&] {
          build.try_reap();
          return build.err().find("repertoire 1/2 ") != std::string::npos && fs::exists(dir / "runs/2/best.genome");
        },
        180s, 100ms))
        << build.err();
    std::this_thread::sleep_for(1s);
    build.signal(SIGTERM);
    const auto status = build.wait(60s);
    ASSERT_TRUE(status) << build.err();
    EXPECT_EQ(test_support::exit_code(*status), 1) << build.err();
    EXPECT_NE(build.err().find("stopped by SIGTERM with 1 of 2 conditions done"), std::string::npos) << build.err();
  }
  // the evolution child was stopped with it: its run ended, none left running
  Result r = regait("archive runs --json --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  for (const json& run : json::parse(r.out)) EXPECT_NE(run["status"], "running") << run.dump();

  r = regait(tiny_build(dir, conditions.string(), "0.3"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("1 of 2 conditions already done"), std::string::npos) << r.err;
  EXPECT_EQ(count(r.err, "repertoire 1/2 "), 0) << r.err;
  EXPECT_EQ(count(r.err, "repertoire 2/2 "), 1) << r.err;
  // the stopped condition starts again from its partial best too
  EXPECT_NE(r.err.find("event=repertoire.condition k=2 condition=ankle_roll_r:weak@0.3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("partial=yes"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("2 conditions done (1 built now, 1 before)"), std::string::npos) << r.out;
  r = regait("repertoire list --archive " + (dir / "a.db").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(count(r.out, "yes (0.30 min)"), 2) << r.out;
}

// The shipped repertoire cut to the walker's outcomes on one mirrored pair of conditions:
// it walks with hip_roll_r locked at 140 and falls with hip_roll_l locked there. `add`
// tries each condition's mirrored best on it: the walker's image becomes hip_roll_l's best.
TEST(RepertoireCli, AddGivesAConditionTheMirrorImageOfItsMirroredBest) {
  const fs::path dir = scratch("rep-add");
  json file = json::parse(read(fs::path(REGAIT_SOURCE_DIR) / "models/repertoire/elvina.json"));
  json kept = json::array();
  for (const json& e : file["entries"])
    if ((e["condition"] == "hip_roll_l:locked@140" || e["condition"] == "hip_roll_r:locked@140") &&
        e["role"] == "reference")
      kept.push_back(e);
  ASSERT_EQ(kept.size(), 2u);
  file["entries"] = kept;
  write_file(dir / "pair.json", file.dump(2));
  const std::string db = " --archive " + (dir / "a.db").string();
  Result r = regait("repertoire import " + (dir / "pair.json").string() + db);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto best_on = [&](const std::string& condition) {
    const Result list = regait("repertoire list" + db);
    EXPECT_EQ(list.status, 0) << list.err;
    std::istringstream lines(list.out);
    for (std::string line; std::getline(lines, line);) {
      std::istringstream words(line);
      std::string c, hash, distance, fell;
      words >> c >> hash >> distance >> fell;
      if (c == condition) return std::make_pair(std::stod(distance), fell);
    }
    ADD_FAILURE() << condition << " not in " << list.out;
    return std::make_pair(0.0, std::string());
  };
  ASSERT_EQ(best_on("hip_roll_l:locked@140").second, "yes");  // the walker falls

  r = regait("repertoire add --threads 2" + db);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("hip_roll_l:locked@140: 0.948 m, no fall"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 evaluations on 2 conditions"), std::string::npos) << r.out;
  EXPECT_NEAR(best_on("hip_roll_l:locked@140").first, 0.948, 0.001);
  EXPECT_EQ(best_on("hip_roll_l:locked@140").second, "no");
  EXPECT_GT(best_on("hip_roll_r:locked@140").first, 0.9);  // unchanged: the walker's own

  // again: nothing new to evaluate; a genome given is evaluated with its image
  r = regait("repertoire add " + std::string(REGAIT_SOURCE_DIR) + "/models/genomes/start.genome" + db);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("0 evaluations on 2 conditions; 0 with a better best"), std::string::npos) << r.out;
  r = regait("repertoire add " + std::string(REGAIT_SOURCE_DIR) + "/tests/daemon/data/edge_walker.genome" + db);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("4 evaluations on 2 conditions"), std::string::npos) << r.out;

  // bad input: a genome file that is not one, an archive that does not exist; nothing written
  write_file(dir / "bad.genome", "1, 2, 9, 12,\n");
  const std::string before = read(dir / "a.db");
  r = regait("repertoire add " + (dir / "bad.genome").string() + db);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("bad.genome"), std::string::npos) << r.err;
  EXPECT_EQ(read(dir / "a.db"), before);
  r = regait("repertoire add --archive " + (dir / "none.db").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "none.db"));
}

}  // namespace
