// src/learn/distributed/process_group.cc — c10d (TCPStore + ProcessGroupGloo) behind learn's Communicator; see
// process_group.h.
#include "learn/distributed/process_group.h"

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <numeric>

#include "posewatch/base/logging.h"

namespace posewatch::learn::internal {
namespace {

std::chrono::milliseconds Timeout(const DistributedOptions& o) {
  return std::chrono::milliseconds(static_cast<int64_t>(o.timeout_seconds * 1000.0));
}

// c10 messages carry a backtrace after the first line.
std::string FirstLine(const std::exception& e) {
  std::string what = e.what();
  const size_t nl = what.find('\n');
  return nl == std::string::npos ? what : what.substr(0, nl);
}

bool IsLoopback(const std::string& host) {
  return host == "localhost" || host.rfind("127.", 0) == 0 || host == "::1";
}

// The Gloo transport device: GLOO_SOCKET_IFNAME when set (as PyTorch does), the loopback interface for a master
// on this machine, else the interface this host's name resolves to.
std::shared_ptr<::gloo::transport::Device> MakeDevice(const DistributedOptions& o) {
  if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname != nullptr && *ifname != '\0') {
    return c10d::ProcessGroupGloo::createDeviceForInterface(ifname);
  }
  if (IsLoopback(o.master_addr)) return c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1");
  return c10d::ProcessGroupGloo::createDefaultDevice();
}

}  // namespace

struct Communicator::Groups {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
};

Communicator::Communicator(const DistributedOptions& options, std::unique_ptr<Groups> groups)
    : options_(options), groups_(std::move(groups)) {}

Communicator::~Communicator() = default;

base::Status Communicator::Failure(const std::string& what, const std::string& message) const {
  return base::UnavailableError("distributed rank " + std::to_string(options_.rank) + " of " +
                                std::to_string(options_.world_size) + ": " + what + ": " + message +
                                " (another rank stopped, crashed or is unreachable; see its log)");
}

base::StatusOr<std::unique_ptr<Communicator>> Communicator::Connect(const DistributedOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (!options.enabled()) return std::unique_ptr<Communicator>();
  auto groups = std::make_unique<Groups>();
  const std::string where = options.master_addr + ":" + std::to_string(options.master_port);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(options.master_port);
    so.isServer = options.rank == 0;
    so.numWorkers = options.world_size;
    so.waitWorkers = true;
    so.timeout = Timeout(options);
    groups->store = c10::make_intrusive<c10d::TCPStore>(options.master_addr, so);
  } catch (const std::exception& e) {
    return base::UnavailableError("distributed rank " + std::to_string(options.rank) + " of " +
                                  std::to_string(options.world_size) + ": rendezvous at " + where + " failed: " +
                                  FirstLine(e) +
                                  (options.rank == 0 ? " (is the port in use?)"
                                                     : " (is rank 0 running, and MASTER_ADDR:MASTER_PORT right?)"));
  }
  try {
    auto gloo = c10d::ProcessGroupGloo::Options::create();
    gloo->timeout = Timeout(options);
    gloo->devices.push_back(MakeDevice(options));
    groups->group = c10::make_intrusive<c10d::ProcessGroupGloo>(groups->store, options.rank, options.world_size,
                                                               gloo);
    // Gloo's full mesh returns on a rank once its own pairs are connected; a peer that has not yet seen the same
    // connection fails with "closed by peer" if this rank leaves and closes it first. The barrier needs every
    // rank's every pair, so after it no rank's rendezvous can still be in flight.
    groups->group->barrier()->wait(Timeout(options));
  } catch (const std::exception& e) {
    return base::UnavailableError("distributed rank " + std::to_string(options.rank) + " of " +
                                  std::to_string(options.world_size) + ": rendezvous of the ranks (Gloo, master " +
                                  where + ") failed: " + FirstLine(e) +
                                  " (are all " + std::to_string(options.world_size) + " ranks running?)");
  }
  POSEWATCH_LOG(kDebug) << "distributed: rank " << options.rank << " of " << options.world_size << " connected via "
                        << where;
  return std::unique_ptr<Communicator>(new Communicator(options, std::move(groups)));
}

namespace {

// One flat tensor of `tensors` (all of one dtype), and back.
torch::Tensor Flatten(const std::vector<torch::Tensor>& tensors) {
  std::vector<torch::Tensor> flat;
  for (const torch::Tensor& t : tensors) flat.push_back(t.detach().reshape({-1}));
  return torch::cat(flat).contiguous();
}
void Unflatten(const torch::Tensor& flat, std::vector<torch::Tensor>& tensors) {
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (torch::Tensor& t : tensors) {
    t.detach().view({-1}).copy_(flat.narrow(0, offset, t.numel()));
    offset += t.numel();
  }
}

}  // namespace

base::Status Communicator::AllReduceSum(std::vector<torch::Tensor>& tensors, const std::string& what) {
  if (tensors.empty()) return base::Status::Ok();
  try {
    std::vector<torch::Tensor> one{Flatten(tensors)};
    groups_->group->allreduce(one)->wait(Timeout(options_));
    Unflatten(one[0], tensors);
  } catch (const std::exception& e) {
    return Failure(what, FirstLine(e));
  }
  return base::Status::Ok();
}

base::Status Communicator::AllReduceMax(std::vector<torch::Tensor>& tensors, const std::string& what) {
  if (tensors.empty()) return base::Status::Ok();
  try {
    std::vector<torch::Tensor> one{Flatten(tensors)};
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp(c10d::ReduceOp::MAX);
    groups_->group->allreduce(one, o)->wait(Timeout(options_));
    Unflatten(one[0], tensors);
  } catch (const std::exception& e) {
    return Failure(what, FirstLine(e));
  }
  return base::Status::Ok();
}

base::Status Communicator::Broadcast(std::vector<torch::Tensor>& tensors, int root, const std::string& what) {
  try {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    for (torch::Tensor& t : tensors) {
      std::vector<torch::Tensor> one{t.detach()};
      if (!one[0].is_contiguous()) return base::InternalError(what + ": broadcast of a non-contiguous tensor");
      groups_->group->broadcast(one, o)->wait(Timeout(options_));
    }
  } catch (const std::exception& e) {
    return Failure(what, FirstLine(e));
  }
  return base::Status::Ok();
}

base::Status Communicator::Barrier(const std::string& what) {
  try {
    groups_->group->barrier()->wait(Timeout(options_));
  } catch (const std::exception& e) {
    return Failure(what, FirstLine(e));
  }
  return base::Status::Ok();
}

base::StatusOr<Communicator::Pending> Communicator::StartAllReduceSum(torch::Tensor flat, const std::string& what) {
  Pending p;
  try {
    std::vector<torch::Tensor> one{flat};
    c10::intrusive_ptr<c10d::Work> work = groups_->group->allreduce(one);
    // The handle keeps its own reference to the Work.
    auto* holder = new c10::intrusive_ptr<c10d::Work>(std::move(work));
    p.work_ = std::shared_ptr<void>(holder, [](void* h) { delete static_cast<c10::intrusive_ptr<c10d::Work>*>(h); });
  } catch (const std::exception& e) {
    return Failure(what, FirstLine(e));
  }
  p.what_ = what;
  p.owner_ = this;
  return p;
}

base::Status Communicator::Pending::Wait() {
  if (work_ == nullptr) return base::Status::Ok();
  auto& work = *static_cast<c10::intrusive_ptr<c10d::Work>*>(work_.get());
  try {
    work->wait(Timeout(owner_->options_));
  } catch (const std::exception& e) {
    work_.reset();
    return owner_->Failure(what_, FirstLine(e));
  }
  work_.reset();
  return base::Status::Ok();
}

Slice RankSlice(const Communicator* comm, int64_t begin, int64_t count) {
  if (comm == nullptr) return {begin, count};
  const int64_t w = comm->world_size(), r = comm->rank();
  const int64_t base = count / w, extra = count % w;
  return {begin + r * base + std::min(r, extra), base + (r < extra ? 1 : 0)};
}

base::Status BroadcastModule(Communicator* comm, torch::nn::Module& module) {
  if (comm == nullptr) return base::Status::Ok();
  std::vector<torch::Tensor> tensors = module.parameters();
  for (const torch::Tensor& b : module.buffers()) tensors.push_back(b);
  return comm->Broadcast(tensors, 0, "broadcasting rank 0's weights");
}

base::Status BroadcastBuffers(Communicator* comm, torch::nn::Module& module) {
  if (comm == nullptr) return base::Status::Ok();
  std::vector<torch::Tensor> tensors = module.buffers();
  return comm->Broadcast(tensors, 0, "broadcasting rank 0's BatchNorm statistics");
}

base::Status StartTogether(Communicator* comm, torch::nn::Module& module, const std::vector<double>& position,
                           const std::string& position_text, const std::string& checkpoint_path) {
  if (comm == nullptr) return base::Status::Ok();
  // max(v) == -max(-v) on every rank exactly when all ranks hold v.
  torch::Tensor t = torch::empty({2 * static_cast<int64_t>(position.size())}, torch::kFloat64);
  for (size_t i = 0; i < position.size(); ++i) {
    t[static_cast<int64_t>(i)] = position[i];
    t[static_cast<int64_t>(position.size() + i)] = -position[i];
  }
  std::vector<torch::Tensor> one{t};
  POSEWATCH_RETURN_IF_ERROR(comm->AllReduceMax(one, "agreeing on the starting step"));
  for (size_t i = 0; i < position.size(); ++i) {
    if (t[static_cast<int64_t>(i)].item<double>() != -t[static_cast<int64_t>(position.size() + i)].item<double>()) {
      return base::FailedPreconditionError(
          "distributed rank " + std::to_string(comm->rank()) + ": the ranks start at different steps (this rank at " +
          position_text + "): with --resume every rank must read the same checkpoint " + checkpoint_path +
          " (a shared file system across machines)");
    }
  }
  return BroadcastModule(comm, module);
}

base::StatusOr<std::vector<double>> SumAcrossRanks(Communicator* comm, const std::vector<double>& values,
                                                   const std::string& what) {
  if (comm == nullptr || values.empty()) return values;
  torch::Tensor t = torch::from_blob(const_cast<double*>(values.data()), {static_cast<int64_t>(values.size())},
                                     torch::kFloat64).clone();
  std::vector<torch::Tensor> one{t};
  POSEWATCH_RETURN_IF_ERROR(comm->AllReduceSum(one, what));
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}

// --- GradientAverager ---------------------------------------------------------------------------------------

GradientAverager::GradientAverager(Communicator* comm, std::vector<torch::Tensor> parameters, int64_t bucket_bytes)
    : comm_(comm), parameters_(std::move(parameters)) {
  if (comm_ == nullptr) return;
  const size_t n = parameters_.size();
  bucket_of_.assign(n, 0);
  slot_of_.assign(n, 0);
  arrived_.assign(n, false);
  // Reverse order: backward produces the last layers' gradients first.
  int64_t bytes = 0;
  for (size_t k = n; k-- > 0;) {
    const torch::Tensor& p = parameters_[k];
    if (buckets_.empty() || bytes >= bucket_bytes) {
      buckets_.emplace_back();
      bytes = 0;
    }
    Bucket& b = buckets_.back();
    bucket_of_[k] = buckets_.size() - 1;
    slot_of_[k] = b.params.size();
    b.offsets.push_back(b.params.empty() ? 0 : b.offsets.back() + parameters_[b.params.back()].numel());
    b.params.push_back(k);
    bytes += p.numel() * static_cast<int64_t>(p.element_size());
  }
  int64_t values = 0;
  for (Bucket& b : buckets_) {
    const int64_t total = b.offsets.back() + parameters_[b.params.back()].numel();
    b.flat = torch::zeros({total}, parameters_[b.params.front()].options().requires_grad(false));
    values += total;
  }
  if (comm_->rank() == 0) {
    POSEWATCH_LOG(kInfo) << "distributed: " << comm_->world_size() << " ranks; " << values << " parameters in "
                         << buckets_.size() << " bucket(s), " << static_cast<double>(values) * 4.0 / 1e6
                         << " MB all-reduced per step";
  }
  for (size_t k = 0; k < n; ++k) {
    if (!parameters_[k].requires_grad()) continue;
    hook_ids_.push_back(static_cast<unsigned>(
        parameters_[k].register_hook([this, k](const torch::Tensor& grad) { OnGradient(k, grad); })));
  }
}

GradientAverager::~GradientAverager() {
  size_t h = 0;
  for (size_t k = 0; k < parameters_.size() && h < hook_ids_.size(); ++k) {
    if (!parameters_[k].requires_grad()) continue;
    parameters_[k].remove_hook(hook_ids_[h++]);
  }
}

void GradientAverager::OnGradient(size_t param, const torch::Tensor& grad) {
  torch::NoGradGuard no_grad;
  Bucket& b = buckets_[bucket_of_[param]];
  const size_t slot = slot_of_[param];
  torch::Tensor dst = b.flat.narrow(0, b.offsets[slot], parameters_[param].numel());
  if (arrived_[param]) {
    dst.add_(grad.reshape({-1}));  // a second gradient for the same parameter in one backward
    return;
  }
  dst.copy_(grad.reshape({-1}));
  arrived_[param] = true;
  b.ready += 1;
  // Launch in bucket order (every rank must issue the collectives in the same order).
  while (next_launch_ < buckets_.size() &&
         buckets_[next_launch_].ready == static_cast<int64_t>(buckets_[next_launch_].params.size())) {
    Launch(buckets_[next_launch_++]);
  }
}

void GradientAverager::Launch(Bucket& b) {
  auto started = comm_->StartAllReduceSum(b.flat, "averaging gradients");
  if (started.ok()) {
    b.pending = std::move(started).value();
  } else {
    b.launch_status = started.status();
  }
}

base::Status GradientAverager::Finish() {
  if (comm_ == nullptr) return base::Status::Ok();
  torch::NoGradGuard no_grad;
  // What backward did not reach: a parameter without a gradient this step contributes its .grad (or zeros).
  for (; next_launch_ < buckets_.size(); ++next_launch_) {
    Bucket& b = buckets_[next_launch_];
    for (size_t s = 0; s < b.params.size(); ++s) {
      const size_t k = b.params[s];
      if (arrived_[k]) continue;
      torch::Tensor dst = b.flat.narrow(0, b.offsets[s], parameters_[k].numel());
      const torch::Tensor& g = parameters_[k].grad();
      if (g.defined()) {
        dst.copy_(g.reshape({-1}));
      } else {
        dst.zero_();
      }
    }
    Launch(b);
  }
  base::Status status = base::Status::Ok();
  const double inv = 1.0 / comm_->world_size();
  for (Bucket& b : buckets_) {
    base::Status s = b.launch_status.ok() ? b.pending.Wait() : b.launch_status;
    if (!s.ok() && status.ok()) status = s;
    b.launch_status = base::Status::Ok();
    b.ready = 0;
    if (!status.ok()) continue;
    b.flat.mul_(inv);
    for (size_t s2 = 0; s2 < b.params.size(); ++s2) {
      torch::Tensor& p = parameters_[b.params[s2]];
      const torch::Tensor avg = b.flat.narrow(0, b.offsets[s2], p.numel()).view(p.sizes());
      if (p.grad().defined()) {
        p.mutable_grad().copy_(avg);
      } else {
        p.mutable_grad() = avg.clone();
      }
    }
  }
  std::fill(arrived_.begin(), arrived_.end(), false);
  next_launch_ = 0;
  return status;
}

}  // namespace posewatch::learn::internal
