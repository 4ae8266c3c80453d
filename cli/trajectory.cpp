#include "cli/trajectory.hpp"

#include <stdexcept>

namespace regait::cli {

TrajectoryWriter::TrajectoryWriter(const std::string& path, const models::RobotModel& model)
    : path_(path), out_(path) {
  if (!out_) throw std::runtime_error(path + ": cannot open for writing");
  out_ << "tick,time_s,torso_x,torso_y,torso_z,head_z";
  for (const auto& body : model.bodies)
    if (body.is_foot) out_ << ',' << body.name << "_x," << body.name << "_y," << body.name << "_z," << body.name << "_contact";
  for (const auto& joint : model.joints) out_ << ',' << joint.name << "_target," << joint.name << "_position";
  // The servo bus's readouts and the true temperature, per joint.
  for (const auto& joint : model.joints) {
    const std::string& n = joint.name;
    out_ << ',' << n << "_temperature_c," << n << "_read_position," << n << "_read_load," << n
         << "_read_temperature_c," << n << "_errors";
  }
  // Sensor readings (noise and dead channels applied), for the sensors the model has.
  for (const auto& body : model.bodies)
    if (body.is_foot) out_ << ',' << body.name << "_switch";
  if (model.sensors.imu) {
    out_ << ",imu_roll,imu_pitch,imu_yaw,imu_rate_forward,imu_rate_left,imu_rate_up,"
            "imu_accel_forward,imu_accel_left,imu_accel_up";
  }
  if (model.sensors.psd) out_ << ",psd_m,psd_in_range";
  if (model.sensors.camera) out_ << ",camera_visible,camera_bearing_h,camera_bearing_v,camera_size";
  out_ << '\n';
  out_.precision(6);
}

void TrajectoryWriter::on_tick(const sim::SimState& s, const sim::ServoTargets& targets) {
  const models::RobotModel& m = s.model();
  const Eigen::Vector3d torso = s.body_position(m.torso_body);
  out_ << s.tick() << ',' << s.time_s() << ',' << torso.x() << ',' << torso.y() << ',' << torso.z()
       << ',' << s.head_position().z();
  for (int f = 0; f < s.foot_count(); ++f) {
    const Eigen::Vector3d p = s.body_position(s.foot_body(f));
    out_ << ',' << p.x() << ',' << p.y() << ',' << p.z() << ',' << (s.foot_in_contact(f) ? 1 : 0);
  }
  const sim::JointUnits measured = s.measured_units();
  for (int j = 0; j < sim::kJointCount; ++j) out_ << ',' << int(targets[j]) << ',' << measured[j];
  for (int j = 0; j < sim::kJointCount; ++j) {
    const sim::ServoReadout r = s.servo_readout(j);
    out_ << ',' << s.servo_temperature(j) << ',' << r.position_units << ',' << r.load << ',' << r.temperature_c
         << ',' << int(r.errors);
  }
  for (int f = 0; f < s.foot_count(); ++f) out_ << ',' << (s.contact_switch(f) ? 1 : 0);
  if (m.sensors.imu) {
    const sim::ImuReading imu = s.imu();
    for (const Eigen::Vector3d* v : {&imu.orientation, &imu.rate, &imu.accel})
      out_ << ',' << v->x() << ',' << v->y() << ',' << v->z();
  }
  if (m.sensors.psd) {
    const sim::PsdReading psd = s.psd();
    out_ << ',' << psd.distance_m << ',' << (psd.in_range ? 1 : 0);
  }
  if (m.sensors.camera) {
    const sim::CameraReading c = s.camera();
    out_ << ',' << (c.visible ? 1 : 0) << ',' << c.bearing_h_rad << ',' << c.bearing_v_rad << ',' << c.size_rad;
  }
  out_ << '\n';
}

void TrajectoryWriter::close() {
  out_.close();
  if (!out_) throw std::runtime_error(path_ + ": writing the trajectory failed");
}

}  // namespace regait::cli
