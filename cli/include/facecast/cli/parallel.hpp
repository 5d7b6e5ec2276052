// Jobs 0..count-1 on a few threads, for the tools and benchmarks that synthesise, decode or
// evaluate many utterances. The first job to throw stops the handing out of new ones; once the
// threads are joined its exception is rethrown on the caller's thread (an exception must never
// leave a std::thread: that terminates the program).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace facecast::cli {

template <class Job>
void parallel_for(std::size_t count, int threads, Job job) {
    std::atomic<std::size_t> next{0};
    std::atomic<bool> failed{false};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto worker = [&] {
        for (;;) {
            const std::size_t i = next++;
            if (i >= count || failed) return;
            try {
                job(i);
            } catch (...) {
                std::lock_guard lock(error_mutex);
                if (!error) error = std::current_exception();
                failed = true;
            }
        }
    };
    const auto n = static_cast<std::size_t>(std::max(1, threads));
    std::vector<std::thread> pool;
    pool.reserve(n);
    for (std::size_t t = 0; t < std::min(n, std::max<std::size_t>(count, 1)); ++t)
        pool.emplace_back(worker);
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace facecast::cli
