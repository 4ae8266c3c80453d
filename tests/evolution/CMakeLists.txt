regait_add_test(evolution/genome LIBS regait_evolution)
