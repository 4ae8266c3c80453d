regait_add_test(hal/hardware_component LIBS regait_hal)
regait_add_test(hal/sim_hal LIBS regait_hal)
regait_add_test(hal/sim_hal_allocation LIBS regait_hal PkgConfig::ODE)
