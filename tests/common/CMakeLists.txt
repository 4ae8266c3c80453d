regait_add_test(common/child_guard)  # the guard and the deadlines every test uses
