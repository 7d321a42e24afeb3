// Detection and tracking speed on nrt-synth's waving cloth (640x360), against OpenCV's DIS
// optical flow (medium preset) on the same frames, single-threaded unless the benchmark's name
// says otherwise. Run: build/bin/tracking_benchmark (see README "Benchmarks").
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>
#include <chrono>
#include <map>
#include <random>
#include <opencv2/video.hpp>

#include "core/check.h"
#include "core/color.h"
#include "core/curved_warp.h"
#include "core/lattice_detector.h"
#include "core/lattice_tracker.h"
#include "core/mesh_align.h"
#include "core/order_statistics.h"
#include "synth/renderer.h"

namespace nrt {
namespace {

struct Shot {
  std::vector<cv::Mat> gray;  // CV_32FC1 in [0, 1].
  TextonPoints init;
};

// Renders (once per texton size) a cloth shot: ~150 textons at 32 px.
const Shot& ClothShot(double texton_px, int frames) {
  static std::map<std::pair<double, int>, Shot> cache;
  auto key = std::make_pair(texton_px, frames);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  synth::SynthOptions o;
  o.scene = synth::SceneKind::kCloth;
  o.texton_px = texton_px;
  o.num_frames = frames;
  o.supersample = 2;
  auto renderer = synth::SynthRenderer::Create(o);
  NRT_CHECK(renderer.ok());
  Shot shot;
  shot.init = (*renderer)->InitPoints();
  for (int k = 0; k < frames; ++k) {
    auto f = (*renderer)->Render(k);
    NRT_CHECK(f.ok());
    shot.gray.push_back(RgbToGrayFloat(f->rgb, Transfer::kSrgb));
  }
  return cache.emplace(key, std::move(shot)).first->second;
}

// threads: 1 = single-threaded, 0 = all cores (OpenCV's default pool; cv::setNumThreads(0)
// would mean "no threading" to OpenCV).
void SetThreads(int64_t threads) { cv::setNumThreads(threads == 0 ? -1 : static_cast<int>(threads)); }

void BM_Detect(benchmark::State& state) {
  SetThreads(state.range(1));
  const Shot& shot = ClothShot(static_cast<double>(state.range(0)), 1);
  size_t textons = 0;
  for (auto _ : state) {
    auto r = DetectLattice(shot.gray[0], shot.init, DetectOptions());
    NRT_CHECK(r.ok());
    textons = r->lattice.textons.size();
  }
  state.counters["textons"] = static_cast<double>(textons);
  cv::setNumThreads(-1);
}
// Texton side 48, 32, 24, 16 px: about 65, 150, 270, 600 textons.
BENCHMARK(BM_Detect)
    ->ArgsProduct({{48, 32, 24, 16}, {1}})
    ->ArgNames({"texton_px", "threads"})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Detect)->Args({32, 0})->ArgNames({"texton_px", "threads"})->Unit(benchmark::kMillisecond);

// One tightly coupled alignment of the whole cloth lattice (~150 textons, full resolution, every
// sample) with the tracker's drift-correcting options, from frame 0's detected lattice onto
// frame 1 with frame 0's textons as templates: the kernel that dominates a tracked frame.
// ms_per_evaluation (one pass over every sample of every cell) measures the kernel alone.
void BM_AlignMesh(benchmark::State& state) {
  SetThreads(1);
  const Shot& shot = ClothShot(32, 2);
  auto detected = DetectLattice(shot.gray[0], shot.init, DetectOptions());
  NRT_CHECK(detected.ok());
  const TextonMesh start = TextonMesh::FromLattice(detected->lattice, Coupling::kTight);
  const std::vector<cv::Mat> templates = ExtractAlignedTextons(
      shot.gray[0], start, detected->template_size, /*curved_warp=*/true);
  const GrayPyramid pyramid = BuildGrayPyramid(shot.gray[1], 1);
  const TemplateBank bank = TemplateBank::Build(templates, 1);
  const MeshAlignOptions options = TrackerOptions().drift_align;
  MeshAlignResult result;
  double ms = 0.0;
  int evaluations = 0;
  for (auto _ : state) {
    TextonMesh mesh = start;
    const auto begin = std::chrono::steady_clock::now();
    result = AlignMesh(pyramid, bank, options, &mesh);
    ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count();
    evaluations += result.evaluations;
  }
  state.counters["iterations"] = result.iterations;
  state.counters["evaluations"] = result.evaluations;
  state.counters["ms_per_evaluation"] = ms / std::max(evaluations, 1);
  state.counters["cells"] = static_cast<double>(start.cells.size());
  cv::setNumThreads(-1);
}
BENCHMARK(BM_AlignMesh)->Unit(benchmark::kMillisecond);

constexpr int kTrackFrames = 16;

void BM_TrackFrame(benchmark::State& state) {
  SetThreads(state.range(0));
  const Shot& shot = ClothShot(32, kTrackFrames);
  double tracked_ms = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    auto tracker = LatticeTracker::Create(shot.gray[0], shot.init, TrackerOptions());
    NRT_CHECK(tracker.ok());
    state.ResumeTiming();
    const auto start = std::chrono::steady_clock::now();
    for (int k = 1; k < kTrackFrames; ++k) {
      auto lattice = (*tracker)->Track(shot.gray[k]);
      NRT_CHECK(lattice.ok());
    }
    tracked_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  state.SetItemsProcessed(state.iterations() * (kTrackFrames - 1));
  state.counters["ms_per_frame"] = tracked_ms / (state.iterations() * (kTrackFrames - 1));
  cv::setNumThreads(-1);
}
BENCHMARK(BM_TrackFrame)->Arg(1)->Arg(0)->ArgName("threads")->Unit(benchmark::kMillisecond);

void BM_DisMediumFrame(benchmark::State& state) {
  SetThreads(state.range(0));
  const Shot& shot = ClothShot(32, kTrackFrames);
  std::vector<cv::Mat> gray8;
  for (const cv::Mat& g : shot.gray) {
    cv::Mat g8;
    g.convertTo(g8, CV_8U, 255.0);
    gray8.push_back(g8);
  }
  auto dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  cv::Mat flow;
  double flow_ms = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    for (int k = 1; k < kTrackFrames; ++k) dis->calc(gray8[k - 1], gray8[k], flow);
    flow_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  state.SetItemsProcessed(state.iterations() * (kTrackFrames - 1));
  state.counters["ms_per_frame"] = flow_ms / (state.iterations() * (kTrackFrames - 1));
  cv::setNumThreads(-1);
}
BENCHMARK(BM_DisMediumFrame)->Arg(1)->Arg(0)->ArgName("threads")->Unit(benchmark::kMillisecond);

// The median of a texton's absolute residuals (KthSmallestNonNegative), as the tracker's
// appearance test takes it three times per texton and measurement: n = 1024 values (a 32 px
// texton's samples). spread:1 draws residual-like magnitudes (exponential); spread:0 values
// that all share their top 11 bits, the select's worst case (its first digit narrows nothing).
void BM_KthSmallestResiduals(benchmark::State& state) {
  std::mt19937 rng(3);
  std::vector<float> v(1024);
  std::exponential_distribution<float> residual(20.0f);
  std::uniform_real_distribution<float> narrow(1.0f, 1.2f);
  for (float& x : v) x = state.range(0) != 0 ? residual(rng) : narrow(rng);
  for (auto _ : state) benchmark::DoNotOptimize(KthSmallestNonNegative(v.data(), v.size(), v.size() / 2));
}
BENCHMARK(BM_KthSmallestResiduals)->Arg(1)->Arg(0)->ArgName("spread");

}  // namespace
}  // namespace nrt

BENCHMARK_MAIN();
