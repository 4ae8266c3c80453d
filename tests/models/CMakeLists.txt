regait_add_test(models/sha256 LIBS regait_models)
