// Fuzzes the reject-rules reader of `score --reject` and `watch --reject` (monitors::ReadRejectRules: the file
// through base::ReadJsonFile, then RejectRulesFromJson).
//
//   make fuzz FUZZERS=reject_rules          # seeds: fuzz/corpus/reject_rules (fuzz/make_seeds.py)
//
// Properties: no crash, no exception (deep nesting included: the reader's depth cap); an error names the file and
// its message is under 4 KiB whatever the input quotes; rules that read write back (RejectRulesToJson) and read
// again to the same rules.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "posewatch/base/logging.h"
#include "posewatch/monitors/reject_rules.h"

using namespace posewatch;

namespace {

bool SameNumber(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  base::SetLogLevel(base::LogLevel::kError);  // the empty-list warning on every such input
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      fuzz::WriteScratch("rules.json", std::string_view(reinterpret_cast<const char*>(data), size));
  base::StatusOr<std::vector<monitors::RejectRule>> rules = monitors::ReadRejectRules(path);
  if (!rules.ok()) {
    FUZZ_CHECK(rules.status().message().find(path) != std::string::npos,
               "error does not name the file: " + rules.status().ToString().substr(0, 300));
    FUZZ_CHECK(rules.status().message().size() < fuzz::kMaxMessageBytes,
               "message of " + std::to_string(rules.status().message().size()) + " bytes");
    return 0;
  }
  base::StatusOr<std::vector<monitors::RejectRule>> back =
      monitors::RejectRulesFromJson(monitors::RejectRulesToJson(*rules, nullptr));
  FUZZ_CHECK(back.ok(), "rules that read do not read back: " + back.status().ToString());
  FUZZ_CHECK(back->size() == rules->size(), "rule count changed in write -> read");
  for (size_t i = 0; i < rules->size(); ++i) {
    const monitors::RejectRule& a = (*rules)[i];
    const monitors::RejectRule& b = (*back)[i];
    FUZZ_CHECK(a.monitor == b.monitor && SameNumber(a.max_badness, b.max_badness) &&
                   a.reject_if_invalid == b.reject_if_invalid && a.bin.feature == b.bin.feature &&
                   SameNumber(a.bin.min_px, b.bin.min_px) && SameNumber(a.bin.max_px, b.bin.max_px) &&
                   a.bin.domain == b.bin.domain && a.guarantee == b.guarantee,
               "rule " + std::to_string(i) + " changed in write -> read");
  }
  return 0;
}
