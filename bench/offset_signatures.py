#!/usr/bin/env python3
"""bench/offset_signatures.py: can the robot, standing still, tell an offset servo?

For the intact body and each leg joint x offset (-20, -10, +10, +20 units), the robot
holds its start pose for 2 s (a one-posture gait table through `regait replay --gait
--trajectory`); its signature is the mean over the last 0.5 s of what the hardware
reports: IMU roll and pitch, the ten leg servos' loads, the two foot switches. Prints
each signature, then how far the offset bodies are from the intact one and, for each,
whether the nearest other body is an offset of the same joint (docs/decisions.md,
"Offsets").

    bench/offset_signatures.py [BUILD]      BUILD defaults to build/
"""
import csv
import math
import os
import subprocess
import sys
import tempfile

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
regait = os.path.join(sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "build"), "regait")
legs = ["hip_roll_l", "hip_pitch_l", "knee_l", "ankle_pitch_l", "ankle_roll_l",
        "hip_roll_r", "hip_pitch_r", "knee_r", "ankle_pitch_r", "ankle_roll_r"]
work = tempfile.mkdtemp(prefix="offset-signatures-")
hold = os.path.join(work, "hold.gait")
with open(hold, "w") as f:  # the start pose of models/elvina.json, held
    f.write("1: 128 112 96 112 128 128 112 96 112 128 128 128\n")
trajectory = os.path.join(work, "t.csv")


def signature(faults):
    args = [regait, "replay", "--gait", hold, "--ticks", "250", "--full", "--trajectory", trajectory, "--json"]
    if faults:
        args += ["--faults", faults]
    subprocess.run(args, capture_output=True, check=True)
    rows = list(csv.DictReader(open(trajectory)))[-62:]
    mean = lambda key: sum(float(r[key]) for r in rows) / len(rows)
    return ([mean("imu_roll"), mean("imu_pitch")] + [mean(j + "_read_load") for j in legs] +
            [mean("foot_l_switch"), mean("foot_r_switch")])


def distance(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


intact = signature("")
print("intact", " ".join("%.3f" % x for x in intact))
bodies = {}
for joint in legs:
    for units in (-20, -10, 10, 20):
        spec = "%s:offset@%d" % (joint, units)
        bodies[spec] = signature(spec)
        print(spec, " ".join("%.3f" % x for x in bodies[spec]))
same_joint = 0
for spec, sig in bodies.items():
    d, nearest = min((distance(sig, other), name) for name, other in bodies.items() if name != spec)
    same = nearest.split(":")[0] == spec.split(":")[0]
    same_joint += same
    if not same:
        print("nearest to %s is %s (%.3f)" % (spec, nearest, d))
print("smallest distance of an offset body from the intact one: %.3f" %
      min(distance(sig, intact) for sig in bodies.values()))
print("the nearest other body is an offset of the same joint for %d of %d" % (same_joint, len(bodies)))
