// src/learn/training/checkpoint.cc — trainer checkpoints and fingerprints (checkpoint.h).
#include "learn/training/checkpoint.h"

#include <algorithm>
#include <stdexcept>

#include "learn/nn/atom_net.h"
#include "learn/nn/json_fields.h"
#include "posewatch/base/file.h"

namespace posewatch::learn::internal {

using nlohmann::json;

json Fingerprint(const json& options, const FingerprintFields& fields) {
  auto listed = [](const std::vector<std::string>& v, const std::string& k) {
    return std::find(v.begin(), v.end(), k) != v.end();
  };
  json f = json::object();
  for (auto it = options.begin(); it != options.end(); ++it) {
    if (listed(fields.trajectory, it.key())) {
      f[it.key()] = it.value();
    } else if (!listed(fields.bookkeeping, it.key())) {
      throw std::logic_error("Fingerprint: options field '" + it.key() +
                             "' is neither a trajectory nor a bookkeeping field: classify it in its trainer");
    }
  }
  return f;
}

std::string FirstDifference(const json& a, const json& b, const std::string& prefix) {
  if (a.is_object() && b.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (!b.contains(it.key())) return prefix + it.key() + " (missing in the checkpoint)";
      std::string d = FirstDifference(it.value(), b.at(it.key()), prefix + it.key() + ".");
      if (!d.empty()) return d;
    }
    for (auto it = b.begin(); it != b.end(); ++it) {
      if (!a.contains(it.key())) return prefix + it.key() + " (only in the checkpoint)";
    }
    return "";
  }
  if (a != b) {
    std::string key = prefix.empty() ? std::string("value") : prefix.substr(0, prefix.size() - 1);
    return key + ": this run has " + base::JsonForMessage(a) + ", the checkpoint " + base::JsonForMessage(b);
  }
  return "";
}

base::Status SaveCheckpoint(const std::string& path, const char* format, json state, const CheckpointParts& parts) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  try {
    torch::serialize::OutputArchive archive, model_archive, optimizer_archive;
    parts.net->save(model_archive);
    parts.optimizer->save(optimizer_archive);
    archive.write("model", model_archive);
    archive.write("optimizer", optimizer_archive);
    if (parts.extra != nullptr) {
      torch::serialize::OutputArchive extra_archive;
      for (size_t i = 0; i < parts.extra->size(); ++i) extra_archive.write("t" + std::to_string(i), (*parts.extra)[i]);
      archive.write("best", extra_archive);
      state["best_tensors"] = parts.extra->size();
    }
    state["format"] = format;
    archive.write("state", c10::IValue(state.dump()));
    archive.save_to(file.temp_path());
  } catch (const std::exception& e) {
    return TorchError(path + ": writing the checkpoint", e);
  }
  return file.Commit();
}

base::StatusOr<json> LoadCheckpoint(const std::string& path, const char* format, const std::string& kind,
                                    const json& fingerprint, const CheckpointParts& parts) {
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string text, OpenCheckpoint(path, format, kind, &archive));
  // OpenCheckpoint parsed it with ParseRecord's caps already: this cannot fail, and the value is safe to copy.
  POSEWATCH_ASSIGN_OR_RETURN(const json state, ParseRecord(text, path + ": checkpoint state"));
  // OpenCheckpoint checked the format only: a missing fingerprint would throw out of here.
  if (!state.contains("fingerprint") || !state.at("fingerprint").is_object()) {
    return base::DataLossError(path + ": checkpoint is incomplete or corrupt: key 'state.fingerprint' missing");
  }
  const std::string diff = FirstDifference(fingerprint, state.at("fingerprint"));
  if (!diff.empty()) {
    return base::FailedPreconditionError(path + ": the checkpoint belongs to a different run: " + diff +
                                         " (remove it or run without --resume)");
  }
  try {
    torch::serialize::InputArchive model_archive, optimizer_archive;
    archive.read("model", model_archive);
    archive.read("optimizer", optimizer_archive);
    parts.net->load(model_archive);
    parts.optimizer->load(optimizer_archive);
    if (parts.extra != nullptr) {
      const size_t count = JsonInteger<size_t>(state.at("best_tensors"));
      torch::serialize::InputArchive extra_archive;
      archive.read("best", extra_archive);
      parts.extra->clear();
      for (size_t i = 0; i < count; ++i) {
        torch::Tensor t;
        extra_archive.read("t" + std::to_string(i), t, /*is_buffer=*/false);
        parts.extra->push_back(t.detach().clone());
      }
    }
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": checkpoint is incomplete or corrupt: " + TorchError("", e).message());
  }
  return state;
}

}  // namespace posewatch::learn::internal
