regait_add_test(daemon/control_loop LIBS regait_daemon)
regait_add_test(daemon/detector LIBS regait_daemon)
