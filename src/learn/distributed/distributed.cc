// src/learn/distributed/distributed.cc — DistributedOptions: validation, JSON, torchrun's environment, --master
// parsing.
#include "posewatch/learn/distributed.h"

#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstdlib>
#include <limits>

#include "posewatch/base/range_check.h"

namespace posewatch::learn {
namespace {

// A whole decimal integer in [lo, hi], or an error naming `what` and the text.
base::StatusOr<int> ParseInt(const std::string& text, const std::string& what, int lo, int hi) {
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || end == nullptr || *end != '\0' || errno == ERANGE || v < lo || v > hi) {
    return base::InvalidArgumentError(what + ": expected an integer in [" + std::to_string(lo) + ", " +
                                      std::to_string(hi) + "], found '" + text + "'");
  }
  return static_cast<int>(v);
}

}  // namespace

base::Status DistributedOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("DistributedOptions", "world_size", world_size, 1, 4096));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("DistributedOptions", "rank", rank, 0, world_size - 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("DistributedOptions", "local_rank", local_rank, 0, world_size - 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("DistributedOptions", "master_port", master_port, 1, 65535));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange("DistributedOptions", "timeout_seconds", timeout_seconds, 1.0, 86400.0));
  if (master_addr.empty()) {
    return base::InvalidArgumentError("DistributedOptions.master_addr: expected a host name or address, found ''");
  }
  return base::Status::Ok();
}

std::string DistributedOptions::ToJson() const {
  nlohmann::json j;
  j["world_size"] = world_size;
  j["rank"] = rank;
  j["local_rank"] = local_rank;
  j["master"] = master_addr + ":" + std::to_string(master_port);
  j["timeout_seconds"] = timeout_seconds;
  j["sync_batch_norm"] = sync_batch_norm;
  return j.dump();
}

base::StatusOr<DistributedOptions> DistributedFromEnvironment(const DistributedOptions& defaults) {
  DistributedOptions o = defaults;
  auto get = [](const char* name) -> const char* {
    const char* v = std::getenv(name);
    return v != nullptr && *v != '\0' ? v : nullptr;
  };
  const int kMax = std::numeric_limits<int>::max();
  if (const char* v = get("WORLD_SIZE")) {
    POSEWATCH_ASSIGN_OR_RETURN(o.world_size, ParseInt(v, "environment variable WORLD_SIZE", 1, 4096));
  }
  if (const char* v = get("RANK")) {
    POSEWATCH_ASSIGN_OR_RETURN(o.rank, ParseInt(v, "environment variable RANK", 0, kMax));
  }
  if (const char* v = get("LOCAL_RANK")) {
    POSEWATCH_ASSIGN_OR_RETURN(o.local_rank, ParseInt(v, "environment variable LOCAL_RANK", 0, kMax));
  }
  if (const char* v = get("MASTER_ADDR")) o.master_addr = v;
  if (const char* v = get("MASTER_PORT")) {
    POSEWATCH_ASSIGN_OR_RETURN(o.master_port, ParseInt(v, "environment variable MASTER_PORT", 1, 65535));
  }
  if (o.rank >= o.world_size) {
    return base::InvalidArgumentError("RANK " + std::to_string(o.rank) + " is not below WORLD_SIZE " +
                                      std::to_string(o.world_size));
  }
  POSEWATCH_RETURN_IF_ERROR(o.Validate());
  return o;
}

base::Status ParseMasterAddress(const std::string& value, const std::string& what, DistributedOptions* options) {
  const size_t colon = value.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == value.size()) {
    return base::InvalidArgumentError(what + ": expected HOST:PORT, found '" + value + "'");
  }
  POSEWATCH_ASSIGN_OR_RETURN(const int port, ParseInt(value.substr(colon + 1), what + " port", 1, 65535));
  options->master_addr = value.substr(0, colon);
  options->master_port = port;
  return base::Status::Ok();
}

}  // namespace posewatch::learn
