// evolution/mirror_image.hpp on the simulated robot: the shipped walker's mirror image
// walks its gait with left and right exchanged, so on the mirror image of a body the
// walker copes with, it walks where the walker itself falls.
#include <gtest/gtest.h>

#include "evolution/genome.hpp"
#include "evolution/mirror_image.hpp"
#include "models/faults.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"

namespace regait::sim {
namespace {

const models::RobotModel& elvina() {
  static const auto model = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return *model;
}

const evolution::Genome& walker() {
  static const evolution::Genome g = evolution::load_genome_file(REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  return g;
}

// The daemon's 20-s evaluation of `genome` on elvina with `faults`.
evolution::Outcome walk(const evolution::Genome& genome, const models::FaultSet& faults) {
  const auto body = std::make_shared<const models::RobotModel>(models::apply(elvina(), faults));
  return SimEvaluator(body, run_preset("default").evaluation).evaluate(genome);
}

TEST(MirrorWalk, TheWalkersImageWalksTheMirroredGait) {
  const auto image = evolution::mirror_image(walker(), joint_layout(elvina()));
  ASSERT_TRUE(image);
  const evolution::Outcome intact = walk(walker(), {}), mirrored = walk(*image, {});
  EXPECT_GT(intact.distance_m, 0.9);
  EXPECT_FALSE(mirrored.fell);
  EXPECT_NEAR(mirrored.distance_m, intact.distance_m, 0.02);
  EXPECT_NEAR(mirrored.heading_deg, -intact.heading_deg, 1.0);

  // The walker walks with its right hip roll locked and falls with its left one locked;
  // its image walks with the left one locked.
  const models::FaultSet right = models::FaultSet::parse("hip_roll_r:locked@140");
  const models::FaultSet left = models::mirror_faults(elvina(), right);
  const evolution::Outcome on_right = walk(walker(), right);
  EXPECT_FALSE(on_right.fell);
  EXPECT_GT(on_right.distance_m, 0.9);
  EXPECT_TRUE(walk(walker(), left).fell);
  const evolution::Outcome image_on_left = walk(*image, left);
  EXPECT_FALSE(image_on_left.fell);
  EXPECT_NEAR(image_on_left.distance_m, on_right.distance_m, 0.02);
}

}  // namespace
}  // namespace regait::sim
