// The fault log on a real archive file: one open row per (source, target, kind), its
// parameters, confidence and evidence written; closing clears the row and only once.
#include "daemon/fault_log.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

namespace {

using namespace regait;
using daemon::FaultLog;

struct Scratch {
  std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("regait-fault-log-" + std::to_string(getpid()));
  Scratch() { std::filesystem::create_directories(dir); }
  ~Scratch() { std::filesystem::remove_all(dir); }
};

TEST(FaultLog, InjectedAndDetectedRowsOpenAndCloseEachOnce) {
  Scratch scratch;
  storage::Archive archive((scratch.dir / "archive.db").string());
  FaultLog log(archive);
  const models::Fault lock = models::FaultSet::parse("knee_l:locked@101").faults().front();
  const auto injected = log.open(FaultLog::Source::injected, lock);
  const auto detected = log.open(FaultLog::Source::detected, lock, 0.75, R"({"frames":3})");
  EXPECT_NE(injected, detected);
  EXPECT_EQ(log.injected_key(injected), FaultLog::key_of(lock));
  EXPECT_EQ(log.injected_key(detected), std::nullopt) << "a diagnosis is no injection";

  auto rows = archive.fault_events(true);
  ASSERT_EQ(rows.size(), 2u);
  for (const auto& r : rows) {
    EXPECT_EQ(r.joint_or_sensor, "knee_l");
    EXPECT_EQ(r.kind, "locked");
    EXPECT_NE(r.params_json.find("101"), std::string::npos) << r.params_json;
    if (r.source == "detected") {
      EXPECT_DOUBLE_EQ(r.confidence.value_or(0), 0.75);
      EXPECT_EQ(r.evidence_json.value_or(""), R"({"frames":3})");
    } else {
      EXPECT_EQ(r.source, "injected");
      EXPECT_FALSE(r.confidence.has_value());
    }
  }

  EXPECT_TRUE(log.close(FaultLog::Source::detected, FaultLog::key_of(lock)));
  EXPECT_FALSE(log.close(FaultLog::Source::detected, FaultLog::key_of(lock))) << "closed once";
  EXPECT_TRUE(log.is_open(FaultLog::Source::injected, FaultLog::key_of(lock)));
  rows = archive.fault_events(true);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows.front().id, injected);
  EXPECT_TRUE(log.close(FaultLog::Source::injected, FaultLog::key_of(lock)));
  EXPECT_TRUE(archive.fault_events(true).empty());
  EXPECT_EQ(archive.fault_events(false).size(), 2u) << "cleared rows stay, with their clearing time";
}

}  // namespace
