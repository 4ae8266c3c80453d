// `regait evolve --archive` and `regait archive ...` end to end through the binary.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_test_util.hpp"

namespace {

using namespace cli_test;
using nlohmann::json;
using namespace std::chrono_literals;

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// One short evolution recorded in an archive, shared by the tests of this suite.
class ArchiveCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("archive"));
    const Result r = regait("evolve --quiet --config " + small_config(*dir_).string() +
                            " --seed 3 --tournaments 20 --threads 2 --out " +
                            (*dir_ / "run").string() + " --archive " + archive().string());
    ASSERT_EQ(r.status, 0) << r.err;
    summary_ = new json(json::parse(read(*dir_ / "run/summary.json")));
  }
  static void TearDownTestSuite() {
    delete summary_;
    delete dir_;
  }

  static fs::path archive() { return *dir_ / "a.db"; }
  static std::string on_archive() { return " --archive " + archive().string(); }
  static const json& summary() { return *summary_; }
  static json best_json(int limit) {
    const Result r = regait("archive best --json --limit " + std::to_string(limit) + on_archive());
    EXPECT_EQ(r.status, 0) << r.err;
    return json::parse(r.out);
  }

  static fs::path* dir_;
  static json* summary_;
};
fs::path* ArchiveCli::dir_ = nullptr;
json* ArchiveCli::summary_ = nullptr;

TEST_F(ArchiveCli, RunsShowsTheFinishedRun) {
  Result r = regait("archive runs" + on_archive());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("finished"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("evolve"), std::string::npos) << r.out;
  r = regait("archive runs --json" + on_archive());
  ASSERT_EQ(r.status, 0) << r.err;
  const json runs = json::parse(r.out);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0]["id"], summary()["run"]);
  EXPECT_EQ(runs[0]["kind"], "evolve");
  EXPECT_EQ(runs[0]["status"], "finished");
  EXPECT_EQ(runs[0]["seed"], 3);
  EXPECT_EQ(runs[0]["config"]["evolution"]["population_size"], 16);
  EXPECT_EQ(runs[0]["body_condition"]["model_name"], "elvina");
  EXPECT_EQ(runs[0]["body_condition"]["faults"], "");
  EXPECT_EQ(runs[0]["best_genome"], summary()["best"]["genome"]);
  EXPECT_EQ(summary()["archive"], archive().string());
}

TEST_F(ArchiveCli, BestListsGenomesByFitnessWithTheRunsBestFirst) {
  const json best = best_json(100);
  ASSERT_GE(best.size(), 2u);
  for (std::size_t i = 0; i < best.size(); ++i) {
    EXPECT_EQ(best[i]["rank"], i + 1);
    EXPECT_EQ(best[i]["hash"].get<std::string>().size(), 64u);
    EXPECT_EQ(best[i]["origin_run"], summary()["run"]);
    EXPECT_FALSE(best[i]["evaluation"]["sim_version"].get<std::string>().empty());
    if (i > 0) {
      EXPECT_GE(best[i - 1]["evaluation"]["fitness"].get<double>(),
                best[i]["evaluation"]["fitness"].get<double>());
    }
  }
  EXPECT_EQ(best[0]["hash"], summary()["best"]["genome"]);
  EXPECT_EQ(best[0]["evaluation"]["fitness"], summary()["best"]["outcome"]["fitness"]);
  EXPECT_EQ(best_json(3).size(), 3u);

  const Result table = regait("archive best --limit 5" + on_archive());
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find(best[0]["hash"].get<std::string>().substr(0, 12)), std::string::npos);
  EXPECT_NE(table.out.find("fitness"), std::string::npos);
  // another body condition has nothing: an empty list, and a note on stderr
  const Result faulty = regait("archive best --json --faults knee_l:limp" + on_archive());
  ASSERT_EQ(faulty.status, 0) << faulty.err;
  EXPECT_EQ(json::parse(faulty.out).size(), 0u);
  EXPECT_NE(faulty.err.find("no evaluations"), std::string::npos) << faulty.err;
}

TEST_F(ArchiveCli, ShowByPrefixPrintsTheListingAndEvaluations) {
  const std::string hash = summary()["best"]["genome"];
  const Result shown = regait("archive show " + hash.substr(0, 10) + on_archive());
  ASSERT_EQ(shown.status, 0) << shown.err;
  const Result listing = regait("show " + (*dir_ / "run/best.genome").string());
  ASSERT_EQ(listing.status, 0) << listing.err;
  EXPECT_NE(shown.out.find(hash), std::string::npos);
  EXPECT_NE(shown.out.find(listing.out), std::string::npos) << shown.out;
  EXPECT_NE(shown.out.find("evaluations:"), std::string::npos);
  EXPECT_NE(shown.out.find("lineage:"), std::string::npos);

  const Result as_json = regait("archive show --json " + hash.substr(0, 8) + on_archive());
  ASSERT_EQ(as_json.status, 0) << as_json.err;
  const json detail = json::parse(as_json.out);
  EXPECT_EQ(detail["genome"]["hash"], hash);
  EXPECT_EQ(detail["genome"]["listing"], listing.out);
  EXPECT_EQ(detail["genome"]["text"], read(*dir_ / "run/best.genome"));
  ASSERT_EQ(detail["evaluations"].size(), 1u);
  EXPECT_EQ(detail["evaluations"][0]["fitness"], summary()["best"]["outcome"]["fitness"]);
  EXPECT_EQ(detail["evaluations"][0]["distance_m"], summary()["best"]["outcome"]["distance_m"]);
}

// `best` is an ID: the first of `archive best`, here the run's best genome.
TEST_F(ArchiveCli, BestIsAnIdForShowLineageAndExport) {
  const std::string hash = summary()["best"]["genome"];
  const Result shown = regait("archive show best" + on_archive());
  ASSERT_EQ(shown.status, 0) << shown.err;
  EXPECT_EQ(shown.out, regait("archive show " + hash + on_archive()).out);
  EXPECT_EQ(best_json(1)[0]["hash"], hash);
  const Result lineage = regait("archive lineage best --json" + on_archive());
  ASSERT_EQ(lineage.status, 0) << lineage.err;
  EXPECT_EQ(json::parse(lineage.out)["genome"]["hash"], hash);
  const fs::path out = *dir_ / "best-export.json";
  ASSERT_EQ(regait("archive export best --out " + out.string() + on_archive()).status, 0);
  EXPECT_EQ(json::parse(read(out))["genome"]["hash"], hash);
  EXPECT_NE(regait("archive show --help").out.find("'best'"), std::string::npos);
}

// An archive with nothing evaluated on the intact robot has no `best`: an error naming it.
TEST(ArchiveCliBest, NoIntactGenomeIsAnErrorNamingTheArchive) {
  const fs::path dir = scratch("archive-no-best");
  const std::string db = (dir / "damaged.db").string();
  ASSERT_EQ(regait("evolve --quiet --config " + small_config(dir).string() + " --tournaments 2 --faults knee_l:limp --out " +
                   (dir / "run").string() + " --archive " + db)
                .status,
            0);
  const Result r = regait("archive show best --archive " + db);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("'best': no genome evaluated on the intact robot"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(db), std::string::npos) << r.err;
}

TEST_F(ArchiveCli, BredGenomesCarryTheirParentsAndLineageListsThem) {
  const json best = best_json(100);
  const auto bred = std::find_if(best.begin(), best.end(),
                                 [](const json& g) { return !g["parent1"].is_null(); });
  ASSERT_NE(bred, best.end()) << "20 tournaments breed 40 children";
  const std::string hash = (*bred)["hash"], parent1 = (*bred)["parent1"];
  EXPECT_EQ((*bred)["parent2"].get<std::string>().size(), 64u);
  EXPECT_NE(parent1, hash);

  const Result table = regait("archive lineage " + hash.substr(0, 12) + on_archive());
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find(parent1.substr(0, 12)), std::string::npos) << table.out;
  const Result as_json = regait("archive lineage --json " + hash + on_archive());
  ASSERT_EQ(as_json.status, 0) << as_json.err;
  const json lineage = json::parse(as_json.out);
  ASSERT_GE(lineage["ancestors"].size(), 1u);
  EXPECT_EQ(lineage["ancestors"][0]["depth"], 1);
  EXPECT_EQ(lineage["ancestors"][0]["hash"], parent1);
  // first-generation genomes have no ancestors
  const auto first = std::find_if(best.begin(), best.end(),
                                  [](const json& g) { return g["parent1"].is_null(); });
  if (first != best.end()) {
    const Result none = regait("archive lineage " + (*first)["hash"].get<std::string>() + on_archive());
    ASSERT_EQ(none.status, 0) << none.err;
    EXPECT_NE(none.out.find("none (first generation)"), std::string::npos) << none.out;
  }
}

TEST_F(ArchiveCli, StatsCsvHasOneRowPerTournamentMatchingStatsCsv) {
  const std::string run = std::to_string(summary()["run"].get<int>());
  const Result r = regait("archive stats " + run + " --csv" + on_archive());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<std::string> lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 21u) << r.out;
  EXPECT_EQ(lines[0],
            "tournament,best_fitness,tournament_best_fitness,mean_length,best_distance_m,evaluations");
  // the same numbers as the run's stats.csv (its evaluations column too), whose
  // tournaments count from 1
  const std::vector<std::string> file = lines_of(read(*dir_ / "run/stats.csv"));
  ASSERT_EQ(file.size(), 21u);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i].substr(0, lines[i].find(',')), std::to_string(i - 1));
    const std::string numbers = lines[i].substr(lines[i].find(',') + 1);
    const std::string expected = file[i].substr(file[i].find(',') + 1);
    EXPECT_EQ(numbers, expected);
  }
  const Result table = regait("archive stats " + run + on_archive());
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find("20 tournaments"), std::string::npos) << table.out;
}

TEST_F(ArchiveCli, ExportThenImportIntoAFreshArchiveRoundTrips) {
  const json best = best_json(100);
  const auto bred = std::find_if(best.begin(), best.end(),
                                 [](const json& g) { return !g["parent1"].is_null(); });
  const std::string hash = (bred != best.end() ? *bred : best[0])["hash"];
  const fs::path out = *dir_ / "export.json";
  Result r = regait("archive export " + hash.substr(0, 16) + " --out " + out.string() + on_archive());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(read(out))["format"], "regait-genome");

  const fs::path fresh = *dir_ / "fresh.db";
  fs::remove(fresh);
  r = regait("archive import " + out.string() + " --archive " + fresh.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("imported 1 file"), std::string::npos) << r.out;

  const auto detail = [&](const fs::path& file) {
    const Result shown = regait("archive show --json " + hash + " --archive " + file.string());
    EXPECT_EQ(shown.status, 0) << shown.err;
    return json::parse(shown.out);
  };
  const json original = detail(archive()), copy = detail(fresh);
  for (const char* key : {"hash", "text", "length", "parent1", "parent2", "created_at", "listing"})
    EXPECT_EQ(copy["genome"][key], original["genome"][key]) << key;
  EXPECT_TRUE(copy["genome"]["origin_run"].is_null()) << "run ids are local to a file";
  EXPECT_EQ(copy["evaluations"], original["evaluations"]);
  EXPECT_EQ(copy["lineage"]["ancestors"].size(), original["lineage"]["ancestors"].size());

  r = regait("archive import " + out.string() + " --archive " + fresh.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find(": 0 new genomes"), std::string::npos) << "import is idempotent: " << r.out;
}

TEST_F(ArchiveCli, BadIdsAndBadFilesExitTwoWithAClearMessage) {
  struct Case {
    std::string args;
    std::string message;
  };
  const fs::path text_file = *dir_ / "not-a-db.db";
  std::ofstream(text_file) << "this is not a database, it is a text file of some length\n";
  const fs::path bad_import = *dir_ / "bad-import.json";
  std::ofstream(bad_import) << R"({"format": "regait-genome", "format_version": 1})";
  const std::vector<Case> cases = {
      {"archive show 3fa9" + on_archive(), "at least 8 hex characters"},
      {"archive show nothex!!" + on_archive(), "genome 'nothex!!'"},
      {"archive show 00000000" + on_archive(), "no genome matches"},
      {"archive show 00000000 --archive /no/such/dir/a.db", "/no/such/dir/a.db"},
      {"archive runs --archive " + text_file.string(), text_file.string()},
      {"archive lineage 0000000000 --archive " + (*dir_ / "missing.db").string(), "missing.db"},
      {"archive stats 999" + on_archive(), "no run 999"},
      {"archive stats one" + on_archive(), "expected a run id"},
      {"archive import " + bad_import.string() + on_archive(), bad_import.string()},
      {"archive import /no/such/export.json" + on_archive(), "/no/such/export.json"},
      {"archive export 00000000" + on_archive(), "--out FILE is required"},
      {"archive best --limit 0" + on_archive(), "--limit"},
      {"archive best --faults knee_l" + on_archive(), "--faults"},
      {"archive frobnicate", "unknown subcommand 'frobnicate'"},
      {"archive", "usage: regait archive"},
      {"archive show", "missing ID"},
  };
  for (const Case& c : cases) {
    const Result r = regait(c.args);
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_EQ(r.err.find("terminate called"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(*dir_ / "missing.db")) << "a query never creates an archive";
}

TEST_F(ArchiveCli, EverySubcommandHasHelp) {
  for (const char* sub : {"best", "show", "lineage", "runs", "stats", "export", "import"}) {
    const Result r = regait(std::string("archive ") + sub + " --help");
    EXPECT_EQ(r.status, 0) << sub << r.err;
    EXPECT_NE(r.out.find(std::string("usage: regait archive ") + sub), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("--archive FILE"), std::string::npos) << r.out;
  }
  const Result r = regait("archive --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("lineage"), std::string::npos);
  EXPECT_NE(regait("evolve --help").out.find("--archive FILE"), std::string::npos);
}

// Without --archive, evolve records into $XDG_DATA_HOME/regait/archive.db (the harness
// points XDG_DATA_HOME into a scratch directory); --no-archive records nothing.
TEST(ArchiveCliDefault, EvolveUsesTheDefaultArchiveUnlessToldNot) {
  const fs::path dir = scratch("archive-default");
  const std::string saved = std::getenv("XDG_DATA_HOME") ? std::getenv("XDG_DATA_HOME") : "";
  isolate_default_archive();
  ::setenv("XDG_DATA_HOME", (dir / "data").c_str(), 1);
  const std::string evolve =
      "evolve --quiet --config " + small_config(dir).string() + " --tournaments 2 --out " + (dir / "run").string();
  Result r = regait(evolve + " --no-archive");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(fs::exists(dir / "data/regait/archive.db"));
  r = regait(evolve);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "data/regait/archive.db")) << "the default path, directories created";
  r = regait("archive runs --json");
  ::setenv("XDG_DATA_HOME", saved.c_str(), 1);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out).size(), 1u);
  EXPECT_EQ(regait(evolve + " --no-archive --archive x.db").status, 2);
}

// A run on a damaged body is keyed by the intact model's hash and the canonical FaultSet
// string, so `archive best --faults` (in any order) finds it.
TEST(ArchiveCliFaults, ADamagedRunIsFoundByItsFaults) {
  const fs::path dir = scratch("archive-faults");
  const std::string db = " --archive " + (dir / "f.db").string();
  const std::string evolve =
      "evolve --quiet --config " + small_config(dir).string() + " --tournaments 4 --out " + (dir / "run").string();
  ASSERT_EQ(regait(evolve + " --faults 'knee_l:limp;ankle_roll_r:weak@0.5'" + db).status, 0);
  ASSERT_EQ(regait(evolve + db).status, 0);
  const Result r = regait("archive runs --json" + db);
  ASSERT_EQ(r.status, 0) << r.err;
  const json runs = json::parse(r.out);  // newest first
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[1]["body_condition"]["faults"], "ankle_roll_r:weak@0.5;knee_l:limp");
  EXPECT_EQ(runs[0]["body_condition"]["faults"], "");
  EXPECT_EQ(runs[0]["body_condition"]["model_hash"], runs[1]["body_condition"]["model_hash"]);

  const Result damaged = regait("archive best --json --faults 'knee_l:limp;ankle_roll_r:weak@0.5'" + db);
  ASSERT_EQ(damaged.status, 0) << damaged.err;
  const json best = json::parse(damaged.out);
  ASSERT_GE(best.size(), 1u);
  EXPECT_EQ(best[0]["evaluation"]["faults"], "ankle_roll_r:weak@0.5;knee_l:limp");
  EXPECT_EQ(best[0]["origin_run"], runs[1]["id"]);
  const Result intact = regait("archive best --json" + db);
  ASSERT_EQ(intact.status, 0) << intact.err;
  // the same seed draws the same first genomes: archived once (origin: the first run),
  // evaluated on both bodies
  const json on_intact = json::parse(intact.out);
  ASSERT_GE(on_intact.size(), 1u);
  EXPECT_EQ(on_intact[0]["evaluation"]["faults"], "");
}

TEST(ArchiveCliSignal, CtrlCDuringEvolveMarksTheRunStopped) {
  const fs::path dir = scratch("archive-sigint");
  const fs::path db = dir / "s.db";
  isolate_default_archive();
  test_support::ChildGuard child({{REGAIT_BINARY, "evolve", "--quiet", "--json-events", "--config",
                                   small_config(dir).string(), "--threads", "1", "--out", (dir / "run").string(),
                                   "--archive", db.string()},
                                  {},
                                  test_support::Output::pipe(),
                                  test_support::Output::file(dir / "evolve.err")});
  // the first new best is reported after the first step: the run is recording by then
  bool started = false;
  const auto deadline = test_support::Clock::now() + 60s;
  while (!started && test_support::Clock::now() < deadline) {
    const auto line = child.read_line(60s);
    if (!line) break;
    started = line->find("\"event\":\"best\"") != std::string::npos;
  }
  ASSERT_TRUE(started) << read(dir / "evolve.err");
  child.signal(SIGINT);
  const auto status = child.wait(60s);
  ASSERT_TRUE(status) << "evolve did not stop on SIGINT\n" << read(dir / "evolve.err");
  EXPECT_EQ(test_support::exit_code(*status), 0) << read(dir / "evolve.err");

  const Result r = regait("archive runs --json --archive " + db.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const json runs = json::parse(r.out);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0]["status"], "stopped");
  EXPECT_FALSE(runs[0]["ended_at"].is_null());
  EXPECT_FALSE(runs[0]["best_genome"].is_null());
  const json summary = json::parse(read(dir / "run/summary.json"));
  EXPECT_EQ(summary["stopped_by"], "interrupted");
  const Result stats = regait("archive stats 1 --csv --archive " + db.string());
  ASSERT_EQ(stats.status, 0) << stats.err;
  EXPECT_EQ(lines_of(stats.out).size(), summary["tournaments"].get<std::size_t>() + 1);
}

}  // namespace
