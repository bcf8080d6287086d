// table_bench.cpp: time impact::Table::lookup() on random in-range queries.
//
// Usage: table_bench TABLE.imptab [batches] [batch_size]
// Queries are drawn once (fixed seed) uniformly over the continuous axes and
// over the indices of discrete axes; each batch of `batch_size` lookups is
// timed with steady_clock and divided by its size. Prints one JSON line:
// median and 99th percentile per lookup over batches (ns), the headroom factor
// to the 1 ms control cycle, and the median and maximum of single timed calls
// (clock overhead subtracted; the maximum includes preemption by the OS).
#include <impact/table.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s TABLE.imptab [batches] [batch_size]\n", argv[0]);
    return 2;
  }
  impact::Table table;
  std::string message;
  if (table.open(argv[1], &message) != impact::OpenStatus::Ok) {
    std::fprintf(stderr, "refusing the table: %s\n", message.c_str());
    return 2;
  }
  const int batches = argc > 2 ? std::atoi(argv[2]) : 2001;
  const int batch = argc > 3 ? std::atoi(argv[3]) : 1000;
  const std::size_t d = table.dims();
  std::mt19937_64 rng(12345);
  std::vector<double> queries(static_cast<std::size_t>(batch) * 16 * d);
  const std::size_t n_queries = queries.size() / d;
  for (std::size_t i = 0; i < n_queries; ++i)
    for (std::size_t a = 0; a < d; ++a) {
      const impact::Axis& ax = table.axes()[a];
      double v;
      if (ax.kind == impact::AxisKind::Discrete)
        v = static_cast<double>(std::uniform_int_distribution<std::uint32_t>(0, ax.count - 1)(rng));
      else
        v = std::uniform_real_distribution<double>(ax.min, ax.max)(rng);
      queries[i * d + a] = v;
    }
  std::vector<double> per_lookup_ns;
  per_lookup_ns.reserve(static_cast<std::size_t>(batches));
  volatile float sink = 0.0f;
  std::size_t ok = 0, next = 0;
  for (int w = 0; w < batches / 10 + 1; ++w)  // warm up caches and branch predictors
    for (int j = 0; j < batch; ++j, next = (next + 1) % n_queries) sink = sink + table.lookup(&queries[next * d]).value;
  for (int b = 0; b < batches; ++b) {
    float acc = 0.0f;
    const auto t0 = std::chrono::steady_clock::now();
    for (int j = 0; j < batch; ++j, next = (next + 1) % n_queries) {
      const impact::Result r = table.lookup(&queries[next * d]);
      acc += r.value;
      ok += r.ok();
    }
    const auto t1 = std::chrono::steady_clock::now();
    sink = sink + acc;
    per_lookup_ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / batch);
  }
  // Single calls, each between two clock reads (as a control loop makes one lookup per cycle);
  // the median cost of an empty pair of clock reads is subtracted.
  const int singles = 100000;
  std::vector<double> single_ns, empty_ns;
  single_ns.reserve(singles);
  empty_ns.reserve(singles);
  for (int j = 0; j < singles; ++j, next = (next + 1) % n_queries) {
    const auto t0 = std::chrono::steady_clock::now();
    const impact::Result r = table.lookup(&queries[next * d]);
    const auto t1 = std::chrono::steady_clock::now();
    sink = sink + r.value;
    const auto t2 = std::chrono::steady_clock::now();
    const auto t3 = std::chrono::steady_clock::now();
    single_ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
    empty_ns.push_back(std::chrono::duration<double, std::nano>(t3 - t2).count());
  }
  std::sort(single_ns.begin(), single_ns.end());
  std::sort(empty_ns.begin(), empty_ns.end());
  const double clock_ns = empty_ns[empty_ns.size() / 2];
  const double single_median = std::max(0.0, single_ns[single_ns.size() / 2] - clock_ns);
  const double single_max = single_ns.back() - clock_ns;
  std::sort(per_lookup_ns.begin(), per_lookup_ns.end());
  const double median = per_lookup_ns[per_lookup_ns.size() / 2];
  const double p99 = per_lookup_ns[std::min(per_lookup_ns.size() - 1, per_lookup_ns.size() * 99 / 100)];
  std::printf("{\"dims\": %zu, \"lookups\": %lld, \"ok_fraction\": %.4f, \"median_ns\": %.2f, \"p99_ns\": %.2f, "
              "\"headroom_vs_1ms\": %.0f, \"single_call_median_ns\": %.2f, \"single_call_max_ns\": %.0f, "
              "\"clock_overhead_ns\": %.2f}\n",
              d, static_cast<long long>(batches) * batch, static_cast<double>(ok) / (double(batches) * batch), median,
              p99, 1e6 / median, single_median, single_max, clock_ns);
  return 0;
}
