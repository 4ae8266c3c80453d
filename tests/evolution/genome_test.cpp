#include "evolution/genome.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "paper_example.hpp"

namespace regait::evolution {
namespace {

using testing::kPaperGenomeListing;
using testing::kPaperGenomeSha256;
using testing::kPaperGenomeText;

// The GenomeError message of parsing `text`, or "" if it parses.
std::string parse_error(std::string_view text) {
  try {
    parse_genome(text);
  } catch (const GenomeError& error) {
    return error.what();
  }
  return "";
}

std::string construction_error(std::vector<Instruction> code) {
  try {
    Genome{std::move(code)};
  } catch (const GenomeError& error) {
    return error.what();
  }
  return "";
}

class TemporaryDirectory {
 public:
  TemporaryDirectory()
      : path_(std::filesystem::temp_directory_path() /
              ("regait-genome-test-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path_);
  }
  ~TemporaryDirectory() { std::filesystem::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::size_t entry_count() const {
    return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(path_),
                                                  std::filesystem::directory_iterator()));
  }

 private:
  std::filesystem::path path_;
};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream stream(text);
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  return lines;
}

TEST(Genome, PaperExampleTextGivesThePaperListing) {
  const Genome genome = parse_genome(kPaperGenomeText);
  EXPECT_EQ(genome.size(), 17u);
  EXPECT_EQ(to_listing(genome), kPaperGenomeListing);
}

TEST(Genome, PaperListingDiffersFromOursOnlyInItsErratumLine3) {
  const std::vector<std::string> ours = lines_of(to_listing(parse_genome(kPaperGenomeText)));
  const std::vector<std::string> printed = lines_of(testing::kPaperPrintedListing);
  ASSERT_EQ(ours.size(), printed.size());
  for (std::size_t i = 0; i < ours.size(); ++i) {
    if (i == 2) {
      EXPECT_EQ(printed[i], "Reg12 = Reg15 / Reg12;");
      EXPECT_EQ(ours[i], "Reg12 = Reg15 * Reg12;");  // op 3 is MUL, as in instruction 1
    } else {
      EXPECT_EQ(ours[i], printed[i]) << "line " << i + 1;
    }
  }
}

TEST(Genome, PaperExampleTextRoundTrips) {
  const Genome genome = parse_genome(kPaperGenomeText);
  EXPECT_EQ(to_text(genome), kPaperGenomeText);
  EXPECT_EQ(parse_genome(to_text(genome)), genome);
}

TEST(Genome, ContentHashIsSha256OfTheText) {
  EXPECT_EQ(content_hash(parse_genome(kPaperGenomeText)), kPaperGenomeSha256);
  EXPECT_EQ(content_hash(Genome{}),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Genome, ParseAcceptsCommentsBlankLinesAndOptionalTrailingComma) {
  const Genome genome = parse_genome(
      "# the first two instructions of the paper's example\n"
      "\n"
      "  8,22,3,12   # no spaces, no trailing comma\r\n"
      "\t19 , 11 , 2 , 16 ,\n"
      "   \n");
  EXPECT_EQ(to_text(genome), "8, 22, 3, 12,\n19, 11, 2, 16,\n");
}

TEST(Genome, EmptyGenomeIsValid) {
  EXPECT_TRUE(parse_genome("").empty());
  EXPECT_TRUE(parse_genome("# nothing here\n\n").empty());
  EXPECT_EQ(to_text(Genome{}), "");
  EXPECT_EQ(to_listing(Genome{}), "");
}

TEST(Genome, EveryOperatorListsInCStyle) {
  const Genome genome({{0, 23, 1, 12}, {1, 2, 2, 13}, {3, 4, 3, 23}, {5, 6, 4, 14}, {7, 8, 5, 15}});
  EXPECT_EQ(to_listing(genome),
            "Reg12 = Reg0 + Reg23;\n"
            "Reg13 = Reg1 - Reg2;\n"
            "Reg23 = Reg3 * Reg4;\n"
            "Reg14 = Reg5 / Reg6;\n"
            "Reg15 = sin(Reg7);\n");
}

TEST(Genome, ConstructorNamesTheFirstBadInstruction) {
  const Instruction good{8, 22, 3, 12};
  EXPECT_EQ(construction_error({good, good, {1, 2, 3, 7}}),
            "instruction 3: dst 7 out of range 12..23");
  EXPECT_EQ(construction_error({{26, 2, 3, 12}}), "instruction 1: src1 26 out of range 0..25");
  EXPECT_EQ(construction_error({good, {1, 30, 3, 12}}),
            "instruction 2: src2 30 out of range 0..25");
  EXPECT_EQ(construction_error({{24, 25, 1, 12}}), "");  // the clock registers are readable
  EXPECT_EQ(construction_error({{1, 2, 0, 12}}), "instruction 1: op 0 out of range 1..5");
  EXPECT_EQ(construction_error({{1, 2, 6, 12}}), "instruction 1: op 6 out of range 1..5");
  EXPECT_EQ(construction_error({{1, 2, 3, 24}}), "instruction 1: dst 24 out of range 12..23");
  EXPECT_EQ(construction_error(std::vector<Instruction>(256, good)), "");
  EXPECT_EQ(construction_error(std::vector<Instruction>(257, good)),
            "genome has 257 instructions, more than the maximum 256");
}

TEST(Genome, MalformedTextsNameTheLine) {
  const std::string header = "# comment\n8, 22, 3, 12,\n\n";  // lines 1..3
  EXPECT_EQ(parse_error(header + "8, 22, 3,\n"), "line 4: expected 4 integers, got 3");
  EXPECT_EQ(parse_error(header + "8, 22, 3\n"), "line 4: expected 4 integers, got 3");
  EXPECT_EQ(parse_error(header + "8, 22, 3, 12, 5\n"), "line 4: expected 4 integers, got 5");
  EXPECT_EQ(parse_error(header + "8, 22, 3, 12,,\n"), "line 4: expected 4 integers, got 5");
  EXPECT_EQ(parse_error(header + "8, x, 3, 12,\n"), "line 4: src2: 'x' is not an integer");
  EXPECT_EQ(parse_error(header + "8, , 3, 12,\n"), "line 4: src2: '' is not an integer");
  EXPECT_EQ(parse_error(header + "8, 2.5, 3, 12,\n"), "line 4: src2: '2.5' is not an integer");
  EXPECT_EQ(parse_error(header + "8 22 3 12\n"), "line 4: expected 4 integers, got 1");
  EXPECT_EQ(parse_error(header + "8, 22, 3, 7,\n"), "line 4: dst 7 out of range 12..23");
  EXPECT_EQ(parse_error(header + "-1, 22, 3, 12,\n"), "line 4: src1 -1 out of range 0..25");
  EXPECT_EQ(parse_error(header + "8, 22, 9, 12,\n"), "line 4: op 9 out of range 1..5");
  EXPECT_EQ(parse_error(header + "99999999999999999999, 22, 3, 12,\n"),
            "line 4: src1: '99999999999999999999' is not an integer");
}

TEST(Genome, ParseRejectsMoreThan256Instructions) {
  std::string text;
  for (int i = 0; i < 257; ++i) text += "8, 22, 3, 12,\n";
  EXPECT_EQ(parse_error(text), "line 257: more than 256 instructions");
}

TEST(Genome, SaveThenLoadGivesTheSameGenomeAndLeavesNoTemporaryFile) {
  const TemporaryDirectory directory;
  const Genome genome = parse_genome(kPaperGenomeText);
  const std::string path = directory.file("best.genome");
  save_genome_file(genome, path);
  save_genome_file(genome, path);  // overwriting is the normal case
  EXPECT_EQ(load_genome_file(path), genome);
  std::ifstream file(path);
  std::stringstream contents;
  contents << file.rdbuf();
  EXPECT_EQ(contents.str(), kPaperGenomeText);
  EXPECT_EQ(directory.entry_count(), 1u);
}

TEST(Genome, FileErrorsNameTheFile) {
  const TemporaryDirectory directory;
  const std::string missing = directory.file("missing.genome");
  try {
    load_genome_file(missing);
    FAIL() << "no error";
  } catch (const GenomeError& error) {
    EXPECT_EQ(std::string(error.what()),
              "cannot open '" + missing + "': No such file or directory");
  }
  const std::string bad = directory.file("bad.genome");
  std::ofstream(bad) << "8, 22, 3, 12,\n8, 22, 3,\n";
  try {
    load_genome_file(bad);
    FAIL() << "no error";
  } catch (const GenomeError& error) {
    EXPECT_EQ(std::string(error.what()), bad + ": line 2: expected 4 integers, got 3");
  }
  const std::string unwritable = directory.file("no-such-dir/best.genome");
  try {
    save_genome_file(Genome{}, unwritable);
    FAIL() << "no error";
  } catch (const GenomeError& error) {
    EXPECT_NE(std::string(error.what()).find(unwritable), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("No such file or directory"), std::string::npos);
  }
}

}  // namespace
}  // namespace regait::evolution
