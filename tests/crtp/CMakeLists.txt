flockd_unit_test(test_crtp
  SOURCES
    test_uri.cpp
    test_packet.cpp
    test_setpoint_codec.cpp
    test_high_level_codec.cpp
    test_supervisor_codec.cpp
    test_localization_codec.cpp
    test_param_log_codec.cpp
    test_platform_codec.cpp
    test_decoder_robustness.cpp
  LIBS flockd_crtp)
