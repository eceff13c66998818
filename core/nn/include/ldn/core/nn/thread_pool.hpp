#pragma once
/// @file thread_pool.hpp
/// @brief A small fixed pool: threads are created once, a parallel_for allocates nothing.
///
/// parallel_for() hands [0, n) out in small contiguous chunks that the threads (the caller
/// included) take from a shared counter until none is left, then waits for the others: when
/// one core is busy with something else (another stage of the pipeline, another process), the
/// other threads take over its share instead of waiting for it. A thread may run several
/// chunks; which thread runs which chunk varies from call to call. One caller at a time (the
/// engine's run()); the pool's workers are owned by the pool and joined in its destructor.
/// Workers may run on any CPU the process's main thread may (not only where their creator was
/// pinned); the calling thread keeps its own placement. Chunks run in the caller's
/// floating-point mode (float_mode.hpp) on every thread.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace ldn::core::nn {

class ThreadPool {
 public:
  /// Chunk body: (context, begin, end, thread index in [0, threads)).
  using Body = void (*)(void* ctx, int begin, int end, int thread) noexcept;

  /// Starts threads - 1 workers (threads >= 1). Throws std::invalid_argument for threads < 1.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  [[nodiscard]] int threads() const noexcept { return threads_; }

  /// Runs body over [0, n) in chunks (see above); returns when all are done.
  void parallel_for(int n, Body body, void* ctx) noexcept;

  /// Convenience: `f(begin, end, thread)` for any callable, without type erasure allocation.
  template <typename F>
  void parallel_for(int n, F&& f) noexcept {
    parallel_for(
        n,
        [](void* c, int b, int e, int t) noexcept {
          (*static_cast<std::remove_reference_t<F>*>(c))(b, e, t);
        },
        static_cast<void*>(&f));
  }

 private:
  void worker(int index) noexcept;
  void run_chunks(int thread) noexcept;

  int threads_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_cv_, done_cv_;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  Body body_ = nullptr;
  void* ctx_ = nullptr;
  int n_ = 0;
  int chunk_ = 1;
  std::uint64_t float_mode_ = 0;  // the caller's (float_mode.hpp), for the workers
  std::atomic<int> next_{0};      // first item not yet handed out
};

}  // namespace ldn::core::nn
