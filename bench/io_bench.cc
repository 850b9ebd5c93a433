// bench_io — throughput of .npy / .npz reading and writing on a GraphCMR-sized array.
//
// A [N,6890,3] float32 vertex array is what prediction files hold; N = 500 gives 41 MB.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "posewatch/io/npy.h"

namespace {

using posewatch::io::NpyArray;
using posewatch::io::NpzReader;
using posewatch::io::NpzWriter;

constexpr int64_t kFrames = 500;
constexpr int64_t kVertices = 6890;

NpyArray Vertices() {
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 0.3f);
  std::vector<float> v(static_cast<size_t>(kFrames * kVertices * 3));
  for (float& x : v) x = noise(rng);
  return NpyArray::FromFloat32({kFrames, kVertices, 3}, v.data());
}

std::string BenchPath(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string("posewatch_bench_io_") +
                                                   std::to_string(::getpid()) + "_" + name)).string();
}

void BM_NpzWrite(benchmark::State& state) {
  const bool compressed = state.range(0) != 0;
  NpzWriter writer;
  writer.Add("pred_vertices", Vertices());
  const std::string path = BenchPath("write.npz");
  for (auto _ : state) {
    if (!writer.Write(path, compressed).ok()) state.SkipWithError("write failed");
  }
  state.SetBytesProcessed(state.iterations() * kFrames * kVertices * 3 * 4);
  std::filesystem::remove(path);
}
BENCHMARK(BM_NpzWrite)->Arg(0)->Arg(1)->ArgName("compressed")->Unit(benchmark::kMillisecond);

void BM_NpzGetFloat32(benchmark::State& state) {
  const bool compressed = state.range(0) != 0;
  NpzWriter writer;
  writer.Add("pred_vertices", Vertices());
  const std::string path = BenchPath(compressed ? "read_c.npz" : "read_s.npz");
  if (!writer.Write(path, compressed).ok()) state.SkipWithError("setup failed");
  auto npz = NpzReader::Open(path);
  if (!npz.ok()) state.SkipWithError("open failed");
  for (auto _ : state) {
    auto a = npz->GetFloat32("pred_vertices", {-1, kVertices, 3});
    if (!a.ok()) state.SkipWithError("read failed");
    benchmark::DoNotOptimize(a->data.data());
  }
  state.SetBytesProcessed(state.iterations() * kFrames * kVertices * 3 * 4);
  std::filesystem::remove(path);
}
BENCHMARK(BM_NpzGetFloat32)->Arg(0)->Arg(1)->ArgName("compressed")->Unit(benchmark::kMillisecond);

void BM_ReadNpy(benchmark::State& state) {
  const std::string path = BenchPath("read.npy");
  if (!posewatch::io::WriteNpy(path, Vertices()).ok()) state.SkipWithError("setup failed");
  for (auto _ : state) {
    auto a = posewatch::io::ReadNpy(path);
    if (!a.ok()) state.SkipWithError("read failed");
    benchmark::DoNotOptimize(a->data());
  }
  state.SetBytesProcessed(state.iterations() * kFrames * kVertices * 3 * 4);
  std::filesystem::remove(path);
}
BENCHMARK(BM_ReadNpy)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
