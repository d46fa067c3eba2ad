flockd_unit_test(test_web SOURCES test_web_server.cpp LIBS flockd_web)
