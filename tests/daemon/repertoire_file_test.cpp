// daemon/repertoire_file.hpp without the binary: the damaged-body choice, the file's
// checks, and an archive -> file -> archive round trip with stub outcomes (no simulation:
// the file's simulator version is this build's).
#include "daemon/repertoire_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "evolution/genome.hpp"
#include "sim/sim_version.hpp"

namespace regait::daemon {
namespace {

namespace fs = std::filesystem;

evolution::Outcome outcome(double distance, bool fell, double fitness = 0.0) {
  evolution::Outcome o;
  o.distance_m = distance;
  o.fell = fell;
  o.fitness = fitness;
  o.survived_ticks = fell ? 900 : 2500;
  o.steps = 10;
  return o;
}

TEST(RepertoireFile, BestOnADamagedBodyNeverPutsAFallerOrAStanderAboveAWalker) {
  std::vector<Candidate> c = {{"a", outcome(1.5, true, 9.0)},    // far, but falls
                              {"b", outcome(0.05, false, 8.0)},  // stands
                              {"c", outcome(0.3, false, -2.0)},  // walks, poor fitness
                              {"d", outcome(0.25, false, 5.0)}};
  EXPECT_EQ(c[best_on_damaged_body(c)].genome_hash, "c");
  c.pop_back();
  c.erase(c.begin() + 2);  // a faller and a stander: the stander
  EXPECT_EQ(c[best_on_damaged_body(c)].genome_hash, "b");
  // equal outcomes: the higher fitness, then the smaller hash
  std::vector<Candidate> tie = {{"f", outcome(0.5, false, 1.0)}, {"e", outcome(0.5, false, 1.0)},
                                {"g", outcome(0.5, false, 0.5)}};
  EXPECT_EQ(tie[best_on_damaged_body(tie)].genome_hash, "e");
}

class RepertoireFileArchive : public ::testing::Test {
 protected:
  fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("regait-repfile-" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }();
  ~RepertoireFileArchive() override { fs::remove_all(dir); }
  std::shared_ptr<const models::RobotModel> model =
      models::load_model_file(std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json");
  std::string model_hash = models::intact_content_hash(*model);

  static storage::GenomeRecord record(const evolution::Genome& g) {
    return {evolution::content_hash(g), evolution::to_text(g), static_cast<int>(g.size()), {}, {}, {}};
  }
  // Three genomes on two conditions; `reference` on both.
  void fill(storage::Archive& archive, const evolution::Genome& reference) {
    const evolution::Genome walker = evolution::parse_genome("8, 22, 3, 12,\n1, 2, 1, 13,\n");
    const evolution::Genome faller = evolution::parse_genome("3, 4, 2, 14,\n");
    const std::vector<storage::GenomeRecord> genomes = {record(reference), record(walker), record(faller)};
    const auto row = [&](const std::string& c, const evolution::Genome& g, const evolution::Outcome& o) {
      return storage::ConditionEvaluation{model_hash, "elvina", c, evolution::content_hash(g), sim::sim_version(),
                                          to_numbers(o)};
    };
    const std::vector<storage::ConditionEvaluation> rows = {
        row("knee_l:limp", reference, outcome(-0.1, true, -1.0)),
        row("knee_l:limp", walker, outcome(0.4, false, 0.7)),
        row("knee_l:limp", faller, outcome(0.9, true, 2.0)),
        row("hip_roll_l:weak@0.3", reference, outcome(0.6, false, 1.0)),
        row("hip_roll_l:weak@0.3", faller, outcome(0.1, true, 0.1)),
        row("", walker, outcome(0.9, false, 2.0))};  // the reference never ran intact: not exported
    archive.write_condition_evaluations(genomes, rows);
  }
};

TEST_F(RepertoireFileArchive, CollectsTheBestAndTheReferencePerConditionAndImportsItBack) {
  const evolution::Genome reference = evolution::parse_genome("0, 1, 1, 12,\n");
  const std::string ref = evolution::content_hash(reference);
  storage::Archive source((dir / "source.db").string());
  fill(source, reference);
  const RepertoireFile r = collect_repertoire(source, *model, std::span(&ref, 1));
  ASSERT_EQ(r.entries.size(), 4u);
  EXPECT_EQ(r.entries[0].condition, "hip_roll_l:weak@0.3");
  EXPECT_EQ(r.entries[0].role, RepertoireRole::best);
  EXPECT_EQ(r.entries[0].genome_hash, ref);  // the reference is the best there
  EXPECT_EQ(r.entries[1].role, RepertoireRole::reference);
  EXPECT_EQ(r.entries[2].condition, "knee_l:limp");
  EXPECT_EQ(r.entries[2].outcome.distance_m, 0.4);  // the walker, not the farther faller
  EXPECT_EQ(r.entries[3].genome_hash, ref);
  EXPECT_EQ(r.model_hash, model_hash);

  const std::string file = (dir / "r.json").string();
  write_repertoire_file(r, file);
  storage::Archive target((dir / "target.db").string());
  const RepertoireImport imported = import_repertoire_file(target, *model, file);
  EXPECT_FALSE(imported.reevaluated);
  EXPECT_EQ(imported.conditions, 2);
  EXPECT_EQ(imported.genomes_added, 2);        // the reference and the walker
  EXPECT_EQ(imported.evaluations_written, 3);  // (reference x 2, walker x 1)
  EXPECT_EQ(to_json_text(collect_repertoire(target, *model, std::span(&ref, 1))), to_json_text(r));
  const RepertoireImport again = import_repertoire_file(target, *model, file);
  EXPECT_EQ(again.genomes_added, 0);
  EXPECT_EQ(again.evaluations_written, 0);
}

std::string error_of(const std::string& path) {
  try {
    read_repertoire_file(path);
  } catch (const RepertoireError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(RepertoireFileArchive, ReadingNamesTheFileAndTheField) {
  const auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = (dir / name).string();
    std::ofstream(path) << text;
    return path;
  };
  const std::string head =
      R"({"format": "regait-repertoire", "version": 1, "model": "elvina", "model_hash": "h", "sim_version": "s", "evaluation": {}, )";
  std::string p = write("a.json", "[1, 2]");
  EXPECT_EQ(error_of(p), "repertoire '" + p + "': expected a JSON object");
  p = write("b.json", R"({"format": "regait-genome"})");
  EXPECT_NE(error_of(p).find("format is 'regait-genome', expected 'regait-repertoire'"), std::string::npos);
  p = write("c.json", head + R"("entries": [{"condition": "knee_l:locked@100.0"}]})");
  EXPECT_NE(error_of(p).find("entries[0].condition: 'knee_l:locked@100.0' is not canonical"), std::string::npos)
      << error_of(p);
  p = write("d.json", head + R"("entries": [{"condition": "knee_l:limp", "genome_hash": "00", "genome": "0, 1, 1, 12,\n"}]})");
  EXPECT_NE(error_of(p).find("genome_hash 00 does not match its genome's text, whose content hash is " +
                             evolution::content_hash(evolution::parse_genome("0, 1, 1, 12,\n"))),
            std::string::npos)
      << error_of(p);
  p = write("e.json", head + R"("entries": 3})");
  EXPECT_NE(error_of(p).find("entries: expected an array"), std::string::npos);
  p = (dir / "missing.json").string();
  EXPECT_NE(error_of(p).find("repertoire '" + p + "': cannot open it"), std::string::npos);
}

TEST_F(RepertoireFileArchive, AConditionThatDoesNotFitTheModelIsRefusedAndNothingWritten) {
  const evolution::Genome reference = evolution::parse_genome("0, 1, 1, 12,\n");
  const std::string ref = evolution::content_hash(reference);
  storage::Archive source((dir / "source.db").string());
  fill(source, reference);
  RepertoireFile r = collect_repertoire(source, *model, std::span(&ref, 1));
  r.entries.back().condition = "knee_x:limp";
  const std::string file = (dir / "bad.json").string();
  write_repertoire_file(r, file);
  storage::Archive target((dir / "target.db").string());
  try {
    import_repertoire_file(target, *model, file);
    FAIL() << "imported";
  } catch (const RepertoireError& e) {
    EXPECT_NE(std::string(e.what()).find("condition 'knee_x:limp' does not fit model 'elvina'"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(target.counts().genomes, 0);
  EXPECT_EQ(target.counts().evaluations, 0);
}

}  // namespace
}  // namespace regait::daemon
