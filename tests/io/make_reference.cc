// io_make_reference OUT_DIR — writes cpp_reference_stored.npz and cpp_reference_compressed.npz with NpzWriter.
// Run by tests/fixtures/io/make_fixtures.py --cpp-tool, which verifies both with numpy before keeping them.
#include <cstdio>

#define POSEWATCH_TEST_DATA ""  // fixture_values.h names data paths; this tool does not read any
#include "io/reference_arrays.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  using posewatch::io::NpzWriter;
  NpzWriter writer;
  for (auto& [key, array] : posewatch::io::testing::ReferenceArrays()) writer.Add(key, std::move(array));
  const std::string dir = argv[1];
  for (const auto& [name, compressed] : {std::pair<const char*, bool>{"cpp_reference_stored.npz", false},
                                        {"cpp_reference_compressed.npz", true}}) {
    const posewatch::base::Status s = writer.Write(dir + "/" + name, compressed);
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
  }
  return 0;
}
