#include "ldn/core/nn/thread_pool.hpp"

#include "ldn/core/nn/float_mode.hpp"

#ifdef __linux__
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#endif

#include <algorithm>
#include <stdexcept>

namespace ldn::core::nn {

ThreadPool::ThreadPool(int threads) : threads_(threads) {
  if (threads < 1) throw std::invalid_argument("thread pool: threads must be >= 1");
  workers_.reserve(static_cast<std::size_t>(threads - 1));
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  start_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::parallel_for(int n, Body body, void* ctx) noexcept {
  if (n <= 0) return;
  if (threads_ == 1 || n == 1) {
    body(ctx, 0, n, 0);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    body_ = body;
    ctx_ = ctx;
    n_ = n;
    // About four chunks per thread: enough to rebalance, few enough to keep rows together.
    chunk_ = std::max(1, n / (4 * threads_));
    float_mode_ = float_mode();
    next_.store(0, std::memory_order_relaxed);
    pending_ = threads_ - 1;
    ++generation_;
  }
  start_cv_.notify_all();
  run_chunks(0);
  std::unique_lock lock(mutex_);
  done_cv_.wait(lock, [this] { return pending_ == 0; });
}

void ThreadPool::run_chunks(int thread) noexcept {
  for (;;) {
    const int begin = next_.fetch_add(chunk_, std::memory_order_relaxed);
    if (begin >= n_) return;
    body_(ctx_, begin, std::min(n_, begin + chunk_), thread);
  }
}

void ThreadPool::worker(int index) noexcept {
#ifdef __linux__
  // A new thread inherits its creator's CPU affinity: an engine built (or rebuilt for a new
  // geometry) inside a pipeline stage pinned to one core would put every worker on that
  // core. Workers take the process's own set instead (the main thread's).
  cpu_set_t allowed;
  if (sched_getaffinity(getpid(), sizeof allowed, &allowed) == 0)
    (void)pthread_setaffinity_np(pthread_self(), sizeof allowed, &allowed);
#endif
  std::uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      start_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    // body_, ctx_, n_, chunk_ and float_mode_ stay fixed until every worker has decremented
    // pending_. The caller's floating-point mode, so that which thread runs a chunk never
    // changes its result (float_mode.hpp).
    if (float_mode() != float_mode_) set_float_mode(float_mode_);
    run_chunks(index);
    {
      std::lock_guard lock(mutex_);
      if (--pending_ == 0) done_cv_.notify_one();
    }
  }
}

}  // namespace ldn::core::nn
