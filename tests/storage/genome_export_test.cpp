// Export / import of genomes as JSON files (storage/genome_export.cpp).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "storage/archive.hpp"
#include "storage_test_util.hpp"

namespace regait::storage {
namespace {

using testing::genome_of;
using testing::hash_of;
using testing::numbers_of;
using testing::TempDir;
using Kind = StorageError::Kind;

std::string read_file(const std::string& path) {
  std::ifstream file(path);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

class ArchiveJsonTest : public ::testing::Test {
 protected:
  TempDir dir;
  Archive source{dir.file("source.db")};
  std::string child_hash;

  void SetUp() override {
    auto parent = genome_of(1);
    auto child = genome_of(2, 5);
    child.parent1 = parent.hash;
    child.parent2 = hash_of(404);  // not archived: kept as a dangling parent hash
    source.put_genome(parent);
    source.put_genome(child);
    child_hash = child.hash;
    const auto intact = source.ensure_body_condition("model", "elvina", "");
    const auto locked = source.ensure_body_condition("model", "elvina", "knee_l:locked@120");
    auto numbers = numbers_of(3.25, 1.0 / 3.0);  // not exactly representable in decimal
    numbers.fell = true;
    numbers.diverged = true;
    source.put_evaluation({child.hash, intact, "sim-a", numbers});
    source.put_evaluation({child.hash, locked, "sim-a", numbers_of(-2.0, 0.0)});
  }
};

TEST_F(ArchiveJsonTest, RoundTripKeepsGenomeEvaluationsAndLineage) {
  const std::string file = dir.file("child.json");
  source.export_genome(child_hash.substr(0, 10), file);
  Archive target(dir.file("target.db"));
  const std::string files[] = {file};
  const ImportSummary summary = target.import_files(files);
  EXPECT_EQ(summary.files, 1);
  EXPECT_EQ(summary.genomes_added, 2);
  EXPECT_EQ(summary.evaluations_written, 2);

  const GenomeDetail original = source.genome_detail(child_hash);
  const GenomeDetail copy = target.genome_detail(child_hash);
  EXPECT_EQ(copy.genome.text, original.genome.text);
  EXPECT_EQ(copy.genome.parent1, original.genome.parent1);
  EXPECT_EQ(copy.genome.parent2, original.genome.parent2);
  EXPECT_EQ(copy.genome.created_at, original.genome.created_at);
  ASSERT_EQ(copy.evaluations.size(), original.evaluations.size());
  for (std::size_t i = 0; i < copy.evaluations.size(); ++i) {
    EXPECT_EQ(copy.evaluations[i].numbers, original.evaluations[i].numbers);  // bit for bit
    EXPECT_EQ(copy.evaluations[i].body_condition.faults, original.evaluations[i].body_condition.faults);
    EXPECT_EQ(copy.evaluations[i].evaluated_at, original.evaluations[i].evaluated_at);
  }
  ASSERT_EQ(copy.lineage.ancestors.size(), 2u);
  EXPECT_TRUE(copy.lineage.ancestors[0].genome.has_value());
  EXPECT_FALSE(copy.lineage.ancestors[1].genome.has_value());
}

TEST_F(ArchiveJsonTest, AGaitTableTravelsAsAGaitTable) {
  const GenomeRecord gait{hash_of(60), "40: 1 2 3 4 5 6 7 8 9 10 11 12\n", 1, std::nullopt, std::nullopt,
                          std::nullopt, GenomeKind::gait};
  source.put_genome(gait);
  const std::string file = dir.file("gait.json");
  source.export_genome(gait.hash, file);
  EXPECT_NE(read_file(file).find("\"kind\": \"gait\""), std::string::npos) << read_file(file);
  Archive target(dir.file("target.db"));
  const std::string files[] = {file};
  target.import_files(files);
  EXPECT_EQ(target.genome(gait.hash).kind, GenomeKind::gait);
  // a program's export carries no kind (files from before kinds import as they did)
  const std::string program = dir.file("program.json");
  source.export_genome(child_hash, program);
  EXPECT_EQ(read_file(program).find("\"kind\""), std::string::npos);
  // an unknown kind is refused by name
  std::string text = read_file(file);
  text.replace(text.find("\"gait\""), 6, "\"walk\"");
  write_file(dir.file("bad.json"), text);
  const std::string bad[] = {dir.file("bad.json")};
  try {
    Archive(dir.file("other.db")).import_files(bad);
    FAIL() << "kind walk imported";
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("kind"), std::string::npos) << e.what();
  }
}

TEST_F(ArchiveJsonTest, ImportIsIdempotent) {
  const std::string file = dir.file("child.json");
  source.export_genome(child_hash, file);
  Archive target(dir.file("target.db"));
  const std::string files[] = {file, file};
  target.import_files(files);
  const ArchiveCounts before = target.counts();
  const ImportSummary again = target.import_files(files);
  EXPECT_EQ(again.genomes_added, 0);
  EXPECT_EQ(again.evaluations_written, 0);
  const ArchiveCounts after = target.counts();
  EXPECT_EQ(after.genomes, before.genomes);
  EXPECT_EQ(after.evaluations, before.evaluations);
  EXPECT_EQ(after.body_conditions, before.body_conditions);
  // Importing into the archive it came from also changes nothing.
  EXPECT_EQ(source.import_files(files).evaluations_written, 0);
}

TEST_F(ArchiveJsonTest, AMalformedFileIsRefusedWithItsReasonAndNothingIsImported) {
  const std::string good = dir.file("good.json");
  source.export_genome(child_hash, good);
  const std::string text = read_file(good);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string copy = text;
    const auto at = copy.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return copy.replace(at, from.size(), to);
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not json {", "not JSON"},
      {replaced("\"fitness\": 3.25", "\"fitness\": 1e999"), "not JSON"},  // out_of_range 406, not parse_error
      {"[1, 2]", "expected a JSON object"},
      {replaced("\"regait-genome\"", "\"something\""), "format"},
      {replaced("\"format_version\": 1", "\"format_version\": 2"), "format_version"},
      {replaced("\"fitness\": 3.25", "\"fitness\": \"high\""), "evaluations[0].fitness: expected a number"},
      {replaced("\"length\": 5", "\"length\": 6"), "length 6 but the text has 5"},
      {replaced("\"faults\": \"knee_l:locked@120\"", "\"faults\": \"knee_l\""), "fault set"},
      {replaced("\"survived_ticks\": 2500", "\"survived_ticks\": -1"), "survived ticks"},
      {replaced("\"evaluated_at\"", "\"evaluated_on\""), "evaluated_at: missing"},
  };
  Archive target(dir.file("target.db"));
  for (const auto& [content, reason] : cases) {
    const std::string bad = dir.file("bad.json");
    write_file(bad, content);
    const std::string files[] = {good, bad};  // the good one first: must not be imported
    try {
      target.import_files(files);
      ADD_FAILURE() << "accepted: " << reason;
    } catch (const StorageError& e) {
      EXPECT_EQ(e.kind(), Kind::invalid_input);
      const std::string message = e.what();
      EXPECT_NE(message.find(bad), std::string::npos) << message;
      EXPECT_NE(message.find(reason), std::string::npos) << message;
      EXPECT_NE(message.find("nothing was imported"), std::string::npos) << message;
    }
    EXPECT_EQ(target.counts().genomes, 0) << reason;
    EXPECT_EQ(target.counts().evaluations, 0) << reason;
  }
  // A time SQLite cannot read is found inside the transaction: still all-or-nothing.
  const std::string bad_time = dir.file("bad_time.json");
  write_file(bad_time, replaced("\"created_at\": \"", "\"created_at\": \"x"));
  const std::string files[] = {good, bad_time};
  EXPECT_THROW(target.import_files(files), StorageError);
  EXPECT_EQ(target.counts().genomes, 0);
  const std::string missing[] = {dir.file("missing.json")};
  EXPECT_THROW(target.import_files(missing), StorageError);
}

TEST_F(ArchiveJsonTest, AHashArchivedWithAnotherTextIsRefused) {
  const std::string file = dir.file("child.json");
  source.export_genome(child_hash, file);
  Archive target(dir.file("target.db"));
  auto impostor = genome_of(99, 5);
  impostor.hash = child_hash;
  target.put_genome(impostor);
  const std::string files[] = {file};
  try {
    target.import_files(files);
    ADD_FAILURE() << "imported over a different genome";
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("another text"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
  EXPECT_EQ(target.counts().genomes, 1);
  EXPECT_EQ(target.counts().evaluations, 0);
}

TEST_F(ArchiveJsonTest, ExportToAnUnwritablePlaceNamesIt) {
  const std::string out = dir.file("no/such/dir/x.json");
  try {
    source.export_genome(child_hash, out);
    ADD_FAILURE();
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), Kind::io);
    EXPECT_NE(std::string(e.what()).find(out), std::string::npos);
  }
  EXPECT_THROW(source.export_genome("abcdef12", dir.file("x.json")), StorageError);
}

}  // namespace
}  // namespace regait::storage
