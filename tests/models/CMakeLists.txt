regait_add_test(models/sha256 LIBS regait_models)
regait_add_test(models/robot_model LIBS regait_models)
regait_add_test(models/fault_set LIBS regait_models)
regait_add_test(models/faults LIBS regait_models)
