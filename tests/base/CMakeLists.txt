posewatch_add_test(base SOURCES base_test.cc quote_test.cc json_reader_test.cc json_fields_test.cc output_file_test.cc DEPS posewatch::base)
