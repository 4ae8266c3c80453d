regait_add_test(hal/hardware_component LIBS regait_hal)
regait_add_test(hal/sim_hal LIBS regait_hal)
regait_add_test(hal/dynamixel_protocol LIBS regait_dxl_protocol)
regait_add_test(hal/dynamixel_emulator LIBS regait_dynamixel)
