// posewatch/base/rng.h — deterministic, platform-independent random numbers.
//
// Every generator and trainer takes a seed; the same seed gives the same numbers on every machine and
// compiler (std:: distributions are implementation-defined, so this class implements its own).
// Independent streams for parallel work come from Fork(), so results do not depend on thread scheduling:
//
//   base::Rng rng(seed);
//   base::Rng per_sample = rng.Fork(sample_index);   // same stream whatever thread runs it
//   double x = per_sample.Normal(0.0, 0.1);
//
// Thread-safety: an Rng is not safe for concurrent use; give each thread its own (Fork).
#pragma once

#include <cstdint>
#include <vector>

namespace posewatch::base {

/// SplitMix64 finaliser: a good 64-bit mixing function used for seeding and forking.
uint64_t Mix64(uint64_t x);

class Rng {
 public:
  explicit Rng(uint64_t seed = 0);

  /// Next raw 64 bits (xoshiro256**).
  uint64_t NextU64();
  /// Uniform in [0, 1), 53-bit resolution.
  double Uniform();
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [0, n); n must be > 0.
  uint64_t UniformInt(uint64_t n);
  /// Uniform integer in [lo, hi] inclusive.
  int64_t UniformInt(int64_t lo, int64_t hi) { return lo + static_cast<int64_t>(UniformInt(uint64_t(hi - lo + 1))); }
  /// Standard normal (Marsaglia polar method).
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  /// True with probability p.
  bool Bernoulli(double p) { return Uniform() < p; }
  /// An independent stream derived from this generator's seed and `stream_id`; does not advance this one.
  Rng Fork(uint64_t stream_id) const;
  /// Fisher–Yates shuffle of indices 0..n-1.
  std::vector<int64_t> Permutation(int64_t n);

  uint64_t seed() const { return seed_; }

 private:
  uint64_t seed_;
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace posewatch::base
