#include "daemon/trajectory.hpp"

#include <stdexcept>

namespace regait::cli {

TrajectoryWriter::TrajectoryWriter(const std::string& path, const models::RobotModel& model)
    : path_(path), out_(path) {
  if (!out_) throw std::runtime_error(path + ": cannot open for writing");
  out_ << "tick,time_s,torso_x,torso_y,torso_z,head_z";
  for (const auto& body : model.bodies)
    if (body.is_foot) out_ << ',' << body.name << "_x," << body.name << "_y," << body.name << "_z," << body.name << "_contact";
  for (const auto& joint : model.joints) out_ << ',' << joint.name << "_target," << joint.name << "_position";
  out_ << '\n';
  out_.precision(6);
}

void TrajectoryWriter::on_tick(const sim::SimState& s, const sim::ServoTargets& targets) {
  const Eigen::Vector3d torso = s.body_position(s.model().torso_body);
  out_ << s.tick() << ',' << s.time_s() << ',' << torso.x() << ',' << torso.y() << ',' << torso.z()
       << ',' << s.head_position().z();
  for (int f = 0; f < s.foot_count(); ++f) {
    const Eigen::Vector3d p = s.body_position(s.foot_body(f));
    out_ << ',' << p.x() << ',' << p.y() << ',' << p.z() << ',' << (s.foot_in_contact(f) ? 1 : 0);
  }
  const sim::JointUnits measured = s.measured_units();
  for (int j = 0; j < sim::kJointCount; ++j) out_ << ',' << int(targets[j]) << ',' << measured[j];
  out_ << '\n';
}

void TrajectoryWriter::close() {
  out_.close();
  if (!out_) throw std::runtime_error(path_ + ": writing the trajectory failed");
}

}  // namespace regait::cli
