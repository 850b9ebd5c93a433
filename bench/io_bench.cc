// bench_io — throughput of .npy / .npz reading and writing on a GraphCMR-sized array.
//
// A [N,6890,3] float32 vertex array is what prediction files hold; N = 500 gives 41 MB.
//
// Hostile-input rows (no input may cost super-linear time): a header at the 1 MiB size limit of each
// shape the parser treats differently, an archive with tens of thousands of members, a CSV with a million cells.
// Each is read (or rejected) in well under a second; the /N argument shows the cost grows linearly.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "io/raw_files.h"
#include "posewatch/base/file.h"
#include "posewatch/io/csv.h"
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

// A header dict of `bytes` bytes: 0 = padding (a valid header, spaces up to the size), 1 = a shape tuple with
// that many extents (rejected: more than 32 dimensions), 2 = a dict with that many distinct keys (rejected:
// unexpected key), 3 = a descr string of that length (rejected), 4 = nested lists (rejected at depth 16).
std::string HostileHeader(int kind, int64_t bytes) {
  const size_t n = static_cast<size_t>(bytes);
  std::string h;
  switch (kind) {
    case 0:
      h = "{'descr': '<f4', 'fortran_order': False, 'shape': (0,), }";
      h.append(n > h.size() ? n - h.size() : 0, ' ');
      break;
    case 1:
      h = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
      while (h.size() + 8 < n) h += "1, ";
      h += "), }";
      break;
    case 2:
      h = "{";
      for (int64_t k = 0; h.size() + 16 < n; ++k) h += "'k" + std::to_string(k) + "': 0, ";
      h += "}";
      break;
    case 3:
      h = "{'descr': '<";
      h.append(n > 64 ? n - 64 : 1, 'f');
      h += "', 'fortran_order': False, 'shape': (1,), }";
      break;
    default:
      h = "{'descr': ";
      while (h.size() + 4 < n) h += "[";
      break;
  }
  return posewatch::io::testing::RawNpy(h);
}

void BM_NpyHostileHeader(benchmark::State& state) {
  const int kind = static_cast<int>(state.range(0));
  const std::string file = HostileHeader(kind, state.range(1));
  std::string outcome;
  for (auto _ : state) {
    auto a = posewatch::io::ParseNpy(file, "hostile.npy");
    benchmark::DoNotOptimize(a);
    if (outcome.empty()) outcome = a.ok() ? "accepted" : std::string(posewatch::base::ToString(a.status().code()));
  }
  static const char* kNames[] = {"padding", "shape_tuple", "many_keys", "long_descr", "nesting"};
  state.SetLabel(std::string(kNames[kind]) + ": " + outcome);
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(file.size()));
}
BENCHMARK(BM_NpyHostileHeader)
    ->ArgsProduct({{0, 1, 2, 3, 4},
                   {(int64_t{1} << 20) - 128, (int64_t{1} << 19), (int64_t{1} << 18), (int64_t{1} << 17)}})
    ->ArgNames({"kind", "bytes"})
    ->Unit(benchmark::kMillisecond);

// An archive of `members` stored one-element members: Open (the zip directory and the key list), then Read of
// the last member.
void BM_NpzManyMembers(benchmark::State& state) {
  const int64_t members = state.range(0);
  std::vector<std::pair<std::string, std::string>> files;
  const float one = 1.0f;
  const std::string npy = posewatch::io::SerializeNpy(NpyArray::FromFloat32({1}, &one));
  for (int64_t k = 0; k < members; ++k) files.emplace_back("m" + std::to_string(k) + ".npy", npy);
  const std::string path = BenchPath("many.npz");
  if (!posewatch::base::WriteFileAtomically(path, posewatch::io::testing::RawStoredZip(files)).ok()) {
    state.SkipWithError("setup failed");
  }
  const std::string last = "m" + std::to_string(members - 1);
  for (auto _ : state) {
    auto npz = NpzReader::Open(path);
    if (!npz.ok() || static_cast<int64_t>(npz->keys().size()) != members) state.SkipWithError("open failed");
    auto a = npz->Read(last);
    if (!a.ok()) state.SkipWithError("read failed");
    benchmark::DoNotOptimize(a->data());
  }
  state.SetItemsProcessed(state.iterations() * members);
  std::filesystem::remove(path);
}
BENCHMARK(BM_NpzManyMembers)->Arg(5000)->Arg(20000)->Arg(60000)->ArgName("members")->Unit(benchmark::kMillisecond);

// A CSV of `cells` numeric cells in 10 columns: ParseCsv, then every column as doubles.
void BM_CsvMillionCells(benchmark::State& state) {
  const int64_t cells = state.range(0);
  posewatch::io::CsvTable table({"c0", "c1", "c2", "c3", "c4", "c5", "c6", "c7", "c8", "c9"});
  std::vector<double> row(10);
  for (int64_t r = 0; r < cells / 10; ++r) {
    for (int c = 0; c < 10; ++c) row[static_cast<size_t>(c)] = 0.001 * static_cast<double>(r * 10 + c);
    if (!table.AddRowDoubles(row).ok()) state.SkipWithError("setup failed");
  }
  const std::string text = posewatch::io::SerializeCsv(table);
  for (auto _ : state) {
    auto t = posewatch::io::ParseCsv(text, "big.csv");
    if (!t.ok()) state.SkipWithError("parse failed");
    for (const std::string& c : t->columns()) {
      auto v = t->GetColumnDouble(c);
      if (!v.ok()) state.SkipWithError("column failed");
      benchmark::DoNotOptimize(v->data());
    }
  }
  state.SetItemsProcessed(state.iterations() * cells);
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(text.size()));
}
BENCHMARK(BM_CsvMillionCells)
    ->Arg(125000)
    ->Arg(250000)
    ->Arg(500000)
    ->Arg(1000000)
    ->ArgName("cells")
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
