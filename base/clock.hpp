#pragma once
// The Clock seam: the steady clock in production; a simulated clock for the mock radio
// and the tests, so a 60 s flight runs in a second, deterministically.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>

namespace flockd {

// Monotonic time since an arbitrary epoch of the clock.
using Nanos = std::chrono::nanoseconds;

class Clock {
 public:
  virtual ~Clock() = default;
  virtual Nanos now() const = 0;
  // Real clock: sleeps. Simulated clock: moves time forward to `t` (never backward).
  virtual void sleep_until(Nanos t) = 0;
  void sleep_for(Nanos d) { sleep_until(now() + d); }
};

class SteadyClock final : public Clock {
 public:
  Nanos now() const override {
    return std::chrono::duration_cast<Nanos>(std::chrono::steady_clock::now().time_since_epoch());
  }
  void sleep_until(Nanos t) override {
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(t)));
  }
};

// Time moves only when someone sleeps or advances it. Safe to read from any thread.
class SimulatedClock final : public Clock {
 public:
  explicit SimulatedClock(Nanos start = Nanos(0)) : now_(start.count()) {}
  Nanos now() const override { return Nanos(now_.load(std::memory_order_acquire)); }
  void sleep_until(Nanos t) override { advance_to(t); }
  void advance(Nanos d) { advance_to(now() + d); }
  void advance_to(Nanos t) {
    std::int64_t cur = now_.load(std::memory_order_acquire);
    while (t.count() > cur &&
           !now_.compare_exchange_weak(cur, t.count(), std::memory_order_acq_rel)) {
    }
  }

 private:
  std::atomic<std::int64_t> now_;
};

// One dongle's own time on a shared SimulatedClock. Dongles on their own USB ports work side
// by side (in real time each has its worker thread): a transfer's sleep moves only its
// dongle's lane, and crtp::run_until steps the lane that is furthest behind, moving the
// shared clock to it, so every dongle gets all of its own air time instead of a share of
// one. now() is never behind the shared clock.
class LaneClock final : public Clock {
 public:
  explicit LaneClock(SimulatedClock& shared) : shared_(shared) {}
  Nanos now() const override {
    return std::max(shared_.now(), Nanos(until_.load(std::memory_order_acquire)));
  }
  void sleep_until(Nanos t) override {
    std::int64_t cur = until_.load(std::memory_order_acquire);
    while (t.count() > cur &&
           !until_.compare_exchange_weak(cur, t.count(), std::memory_order_acq_rel)) {
    }
  }
  SimulatedClock& shared() const { return shared_; }

 private:
  SimulatedClock& shared_;
  std::atomic<std::int64_t> until_{0};
};

inline double to_seconds(Nanos t) {
  return std::chrono::duration<double>(t).count();
}
inline Nanos from_seconds(double s) {
  return std::chrono::duration_cast<Nanos>(std::chrono::duration<double>(s));
}

}  // namespace flockd
