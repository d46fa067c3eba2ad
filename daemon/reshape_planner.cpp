#include "daemon/reshape_planner.hpp"

#include <pthread.h>
#include <sched.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <exception>
#include <utility>

namespace flockd::daemon {

ReshapeOutcome plan_reshape(const ReshapeJob& job) {
  const auto started = std::chrono::steady_clock::now();
  ReshapeOutcome out;
  out.id = job.id;
  if (job.landing) {
    out.landing_plan = formation::plan_landing(*job.landing);
    out.planning_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return out;
  }
  const std::size_t n = job.request.from.size();
  std::optional<formation::Transition> best;
  std::string last_error = "no candidate shape";
  formation::TransitionRequest req = job.request;
  if (job.fixed_targets) {
    out.plan = formation::plan_transition(req, job.limits);
    out.planning_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return out;
  }
  for (const double phase : job.phases) {
    formation::ShapeSpec spec = job.shape;
    spec.phase += phase;
    const formation::FormationShape fs(spec, job.formation_limits);
    auto slots = fs.slots(n);
    if (!slots) {
      last_error = slots.error().message;
      continue;
    }
    req.to = std::move(*slots);
    // Only a faster plan could replace the best so far: the planner gives up sooner.
    formation::TransitionLimits limits = job.limits;
    if (best && best->keeps_clear()) limits.max_duration = std::max(0.1, best->duration() - 0.05);
    auto planned = formation::plan_transition(req, limits);
    if (!planned) {
      last_error = planned.error();
      continue;
    }
    // A plan clear of every keep-out before a best-effort one; then the unrotated shape
    // unless a rotation is clearly faster (or, both best effort, goes less deep).
    const bool better = !best || (planned->keeps_clear() && !best->keeps_clear()) ||
                        (planned->keeps_clear() == best->keeps_clear() &&
                         (planned->keeps_clear() ? planned->duration() < best->duration() - 0.05
                                                 : planned->min_keep_out_clearance() >
                                                       best->min_keep_out_clearance() + 1e-3));
    if (better) best = std::move(*planned);
  }
  if (best) {
    out.plan = std::move(*best);
  } else {
    out.plan = unexpected(std::move(last_error));
  }
  out.planning_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return out;
}

ReshapeWorker::ReshapeWorker() : thread_([this] { run(); }) {}

ReshapeWorker::~ReshapeWorker() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void ReshapeWorker::submit(ReshapeJob job) {
  {
    std::lock_guard lock(mutex_);
    queued_ = std::move(job);
  }
  wake_.notify_all();
}

std::optional<ReshapeOutcome> ReshapeWorker::poll() {
  std::lock_guard lock(mutex_);
  if (done_.empty()) return std::nullopt;
  ReshapeOutcome o = std::move(done_.front());
  done_.erase(done_.begin());
  return o;
}

void ReshapeWorker::wait_idle() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [this] { return !busy_ && !queued_; });
}

void ReshapeWorker::run() {
  // A thread inherits its creator's policy: under stream.priority the planner would take
  // the core from the tick it exists to spare. Lowering is always permitted.
  sched_param normal{};
  if (const int err = pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal); err != 0) {
    spdlog::warn(
        "planner: could not leave the stream's priority ({}); reshapes are planned "
        "at it",
        std::strerror(err));
  }
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || queued_.has_value(); });
    if (stop_) return;
    ReshapeJob job = std::move(*queued_);
    queued_.reset();
    busy_ = true;
    lock.unlock();
    ReshapeOutcome out;
    try {
      out = plan_reshape(job);
    } catch (const std::exception& e) {
      // A bug, but not one to take the station down with: the mission gets "no plan" and
      // holds the slots.
      out.id = job.id;
      out.plan = unexpected(std::string("planner failed: ") + e.what());
    }
    lock.lock();
    done_.push_back(std::move(out));
    busy_ = false;
    idle_.notify_all();
  }
}

}  // namespace flockd::daemon
