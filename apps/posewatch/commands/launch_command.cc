// `posewatch launch` — starts N local ranks of a distributed posewatch command (torchrun's contract), forwards
// Ctrl-C to them, stops the others when one fails, and returns the first failing rank's status.
//
//   posewatch launch --nproc 2 -- train --data out/demo/studio --out atom.pt
//   posewatch launch --nproc 2 -- train-estimator --out est.pt --samples 16000
//   # two machines, 2 ranks each (the same command on both; node 0's address reachable from node 1):
//   node0$ posewatch launch --nnodes 2 --node-rank 0 --nproc 2 --master node0:29500 -- train ...
//   node1$ posewatch launch --nnodes 2 --node-rank 1 --nproc 2 --master node0:29500 -- train ...
//
// Each rank is this executable run with the arguments after `--` and the environment of torchrun: WORLD_SIZE,
// RANK, LOCAL_RANK, LOCAL_WORLD_SIZE, MASTER_ADDR, MASTER_PORT, plus POSEWATCH_THREADS and OMP_NUM_THREADS (the
// machine's cores split between the local ranks unless --threads-per-rank says otherwise). One machine without
// --master: 127.0.0.1 and a free port. Ranks run in process groups of their own (a terminal's Ctrl-C reaches the
// launcher only, which forwards SIGINT once to each) and get SIGTERM if the launcher dies.
// Exit status: 0 when every rank exited 0; else the first failing rank's exit code (128 + N for signal N), after
// the others were sent SIGTERM and, 10 s later, SIGKILL. Errors before any rank starts: 2 (usage) or 1.
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <netinet/in.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "../command.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"

extern char** environ;

namespace posewatch::cli {
namespace {

std::atomic<int> g_forward_signal{0};

void OnSignal(int sig) { g_forward_signal.store(sig); }

// A TCP port on 127.0.0.1 that nobody listens on now.
base::StatusOr<int> FreeLocalPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return base::UnavailableError(std::string("launch: socket(): ") + std::strerror(errno));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(addr);
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0;
  ::close(fd);
  if (!ok) return base::UnavailableError(std::string("launch: no free local port: ") + std::strerror(errno));
  return static_cast<int>(ntohs(addr.sin_port));
}

std::string SelfExecutable() {
  std::vector<char> buf(4096);
  const ssize_t n = ::readlink("/proc/self/exe", buf.data(), buf.size() - 1);
  return n > 0 ? std::string(buf.data(), static_cast<size_t>(n)) : std::string("posewatch");
}

std::string DescribeExit(int status) {
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return "was killed by signal " + std::to_string(sig) + " (" + std::string(strsignal(sig)) + ")";
  }
  return "stopped";
}

int ExitCodeOf(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 1;
}

class LaunchCommand : public Command {
 public:
  std::string name() const override { return "launch"; }
  std::string help() const override {
    return "Start N local ranks of a distributed command (train, train-estimator) with torchrun's environment";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--nproc", nproc_, "Ranks to start on this machine")->required()->check(CLI::Range(1, 256));
    app.add_option("--nnodes", nnodes_, "Machines taking part (each runs this same launch)")
        ->check(CLI::Range(1, 4096))
        ->capture_default_str();
    app.add_option("--node-rank", node_rank_, "This machine's index in [0, nnodes)")
        ->check(CLI::Range(0, 4095))
        ->capture_default_str();
    app.add_option("--master", master_,
                   "HOST:PORT of rank 0 (node 0); default for one machine: 127.0.0.1 and a free port");
    app.add_option("--threads-per-rank", threads_per_rank_,
                   "Threads of each rank (0 = this machine's cores / nproc, at least 1)")
        ->check(CLI::Range(0, 1024))
        ->capture_default_str();
    app.add_option("--grace", grace_s_, "Seconds between SIGTERM and SIGKILL when stopping the other ranks")
        ->check(CLI::Range(0.0, 3600.0))
        ->capture_default_str();
    app.add_option("command", command_, "The command to run on every rank, after --: train or train-estimator")
        ->required();
  }

  base::Status Run(const GlobalFlags& global) override {
    if (node_rank_ >= nnodes_) {
      return base::InvalidArgumentError("--node-rank " + std::to_string(node_rank_) + ": expected < --nnodes " +
                                        std::to_string(nnodes_));
    }
    // Only the data-parallel commands: any other would run N times over the same outputs.
    const std::string& sub = command_.front();
    if (sub != "train" && sub != "train-estimator") {
      return base::InvalidArgumentError("launch: expected the command train or train-estimator after --, found '" +
                                        sub + "'" +
                                        (sub == "score" ? " (score a dataset on several machines with --shard K/N)"
                                                        : ""));
    }
    std::string addr = "127.0.0.1";
    int port = 0;
    POSEWATCH_RETURN_IF_ERROR(MasterAddress(&addr, &port));
    const int threads = threads_per_rank_ > 0 ? threads_per_rank_ : std::max(1, base::HardwareThreads() / nproc_);
    const int world = nnodes_ * nproc_;
    POSEWATCH_LOG(kInfo) << "launch: " << nproc_ << " rank(s) here of " << world << ", master " << addr << ":" << port
                         << ", " << threads << " thread(s) each";

    struct sigaction sa {};
    sa.sa_handler = OnSignal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    const std::string exe = SelfExecutable();
    std::vector<pid_t> pids;
    for (int local = 0; local < nproc_; ++local) {
      const int rank = node_rank_ * nproc_ + local;
      std::vector<std::string> env = RankEnvironment(rank, local, world, addr, port, threads);
      std::vector<std::string> args = {exe};
      if (global.quiet) args.push_back("--quiet");
      args.insert(args.end(), command_.begin(), command_.end());
      const pid_t pid = StartRank(exe, &args, &env);
      if (pid < 0) {
        StopAll(pids, SIGKILL);
        return base::UnavailableError(std::string("launch: fork(): ") + std::strerror(errno));
      }
      pids.push_back(pid);
    }
    return Supervise(pids);
  }

 private:
  // The rendezvous address: --master's HOST:PORT, or a free local port on 127.0.0.1 for one machine.
  base::Status MasterAddress(std::string* addr, int* port) const {
    if (master_.empty()) {
      if (nnodes_ > 1) return base::InvalidArgumentError("--master: required with --nnodes > 1 (HOST:PORT of node 0)");
      POSEWATCH_ASSIGN_OR_RETURN(*port, FreeLocalPort());
      return base::Status::Ok();
    }
    const size_t colon = master_.rfind(':');
    const std::string port_text = colon == std::string::npos ? "" : master_.substr(colon + 1);
    char* end = nullptr;
    const long p = port_text.empty() ? 0 : std::strtol(port_text.c_str(), &end, 10);
    if (colon == 0 || port_text.empty() || *end != '\0' || p < 1 || p > 65535) {
      return base::InvalidArgumentError("--master: expected HOST:PORT, found '" + master_ + "'");
    }
    *addr = master_.substr(0, colon);
    *port = static_cast<int>(p);
    return base::Status::Ok();
  }

  // A rank's environment: the rendezvous variables and thread counts, then the launcher's own environment
  // without the variables set here.
  std::vector<std::string> RankEnvironment(int rank, int local, int world, const std::string& addr, int port,
                                           int threads) const {
    std::vector<std::string> env = {"WORLD_SIZE=" + std::to_string(world),
                                    "RANK=" + std::to_string(rank),
                                    "LOCAL_RANK=" + std::to_string(local),
                                    "LOCAL_WORLD_SIZE=" + std::to_string(nproc_),
                                    "MASTER_ADDR=" + addr,
                                    "MASTER_PORT=" + std::to_string(port),
                                    "POSEWATCH_THREADS=" + std::to_string(threads),
                                    "OMP_NUM_THREADS=" + std::to_string(threads)};
    for (char** e = environ; *e != nullptr; ++e) {
      const std::string kv = *e;
      const std::string key = kv.substr(0, kv.find('='));
      const bool ours = std::any_of(env.begin(), env.end(),
                                    [&](const std::string& s) { return s.compare(0, key.size() + 1, key + "=") == 0; });
      if (!ours) env.push_back(kv);
    }
    return env;
  }

  // Forks and execs one rank; returns its pid, or -1 when fork() failed (errno says why).
  static pid_t StartRank(const std::string& exe, std::vector<std::string>* args, std::vector<std::string>* env) {
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid != 0) return pid;
    ::setpgid(0, 0);                  // Ctrl-C reaches the launcher, which forwards it once
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // the launcher's death stops the ranks
    if (::getppid() != parent) ::_exit(1);
    std::vector<char*> argv, envp;
    for (std::string& a : *args) argv.push_back(a.data());
    argv.push_back(nullptr);
    for (std::string& e : *env) envp.push_back(e.data());
    envp.push_back(nullptr);
    ::execve(exe.c_str(), argv.data(), envp.data());
    std::fprintf(stderr, "posewatch launch: cannot run %s: %s\n", exe.c_str(), std::strerror(errno));
    ::_exit(127);
  }

  static void StopAll(const std::vector<pid_t>& pids, int sig) {
    for (pid_t p : pids) {
      if (p > 0) ::kill(p, sig);
    }
  }

  // Waits for the ranks; the first failure stops the others. The exit code is carried in the returned status.
  base::Status Supervise(std::vector<pid_t> pids) {
    int first_failure = -1, first_status = 0, live = static_cast<int>(pids.size());
    bool forwarded = false;
    auto stop_deadline = std::chrono::steady_clock::time_point::max();
    while (live > 0) {
      const int sig = g_forward_signal.exchange(0);
      if (sig != 0) {
        POSEWATCH_LOG(kWarning) << "launch: " << strsignal(sig) << ": forwarding it to the ranks";
        StopAll(pids, sig);
        forwarded = true;
      }
      int status = 0;
      const pid_t done = ::waitpid(-1, &status, WNOHANG);
      if (done > 0) {
        const auto it = std::find(pids.begin(), pids.end(), done);
        if (it == pids.end()) continue;
        const int rank = node_rank_ * nproc_ + static_cast<int>(it - pids.begin());
        *it = -1;
        --live;
        const bool failed = !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
        if (failed && first_failure < 0) {
          first_failure = rank;
          first_status = status;
          if (live > 0) {
            std::cerr << "posewatch launch: rank " << rank << " (pid " << done << ") " << DescribeExit(status)
                      << "; stopping the other " << live << " rank(s)\n";
            StopAll(pids, SIGTERM);
            stop_deadline = std::chrono::steady_clock::now() +
                            std::chrono::milliseconds(static_cast<int64_t>(grace_s_ * 1000.0));
          }
        }
        continue;
      }
      if (std::chrono::steady_clock::now() > stop_deadline) {
        StopAll(pids, SIGKILL);
        stop_deadline = std::chrono::steady_clock::time_point::max();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (first_failure < 0) return base::Status::Ok();
    std::cerr << "posewatch launch: rank " << first_failure << " " << DescribeExit(first_status)
              << (forwarded ? " after the forwarded signal" : "") << "\n";
    exit_code_ = ExitCodeOf(first_status);
    return base::UnavailableError("launch: rank " + std::to_string(first_failure) + " " + DescribeExit(first_status));
  }

 public:
  int ExitCodeFor(const base::Status& status) const override {
    return exit_code_ != 0 ? exit_code_ : Command::ExitCodeFor(status);
  }

 private:
  int exit_code_ = 0;  // the first failing rank's, once one failed
  int nproc_ = 1;
  int nnodes_ = 1;
  int node_rank_ = 0;
  std::string master_;
  int threads_per_rank_ = 0;
  double grace_s_ = 10.0;
  std::vector<std::string> command_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(LaunchCommand)
}  // namespace posewatch::cli
