// src/learn/atom/atom_examples.cc — the per-example random stream of ATOM training (learn/atom_examples.h).
#include "posewatch/learn/atom_examples.h"

namespace posewatch::learn {
namespace {
constexpr uint64_t kExampleStreamSalt = 0x41544f4d41554721ULL;  // "ATOMAUG!"
}  // namespace

base::Rng ExampleRng(uint64_t seed, int epoch, int64_t index) {
  return base::Rng(base::Mix64(seed ^ kExampleStreamSalt))
      .Fork(static_cast<uint64_t>(epoch))
      .Fork(static_cast<uint64_t>(index));
}

}  // namespace posewatch::learn
