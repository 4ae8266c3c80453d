regait_add_test(sim/sim_state LIBS regait_sim)
regait_add_test(sim/evaluation LIBS regait_sim)
regait_add_test(sim/fitness LIBS regait_sim)
