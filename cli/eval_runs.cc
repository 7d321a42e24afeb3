#include "cli/eval_runs.h"

#include "core/atomic_file.h"
#include "core/lattice_io.h"
#include "editing/media.h"

namespace nrt::cli {

StatusOr<EvalResult> ScoreFiles(const std::string& gt_path,
                                const std::string& track_path,
                                const EvalOptions& options) {
  NRT_ASSIGN_OR_RETURN(const LatticeSequence gt, ReadLatticeFile(gt_path));
  NRT_ASSIGN_OR_RETURN(const LatticeSequence track, ReadLatticeFile(track_path));
  return EvaluateTrack(gt, track, options, gt_path, track_path);
}

StatusOr<BaselineRun> RunBaselineOnFiles(
    const std::string& video,
    const std::string& gt_path,
    const BaselineOptions& baseline_options,
    const EvalOptions& eval_options,
    const std::string& track_out,
    const std::function<bool(const BaselineProgress&)>& progress) {
  if (!track_out.empty()) NRT_RETURN_IF_ERROR(CheckWritableOutput(track_out));
  NRT_ASSIGN_OR_RETURN(const LatticeSequence gt, ReadLatticeFile(gt_path));
  if (gt.frames.empty()) return InvalidArgument(gt_path + ": has no frames");
  NRT_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> source, OpenFrameSource(video));
  const SourceInfo& info = source->info();
  if (info.width != gt.width || info.height != gt.height) {
    return InvalidArgument(video + ": frame size " + std::to_string(info.width) + "x" +
                           std::to_string(info.height) + " differs from " + gt_path + "'s " +
                           std::to_string(gt.width) + "x" + std::to_string(gt.height));
  }
  BaselineRun run;
  NRT_ASSIGN_OR_RETURN(run.baseline, RunBaseline(*source, gt, baseline_options, progress));
  if (!track_out.empty()) NRT_RETURN_IF_ERROR(WriteLatticeFile(track_out, run.baseline.track));
  NRT_ASSIGN_OR_RETURN(
      run.eval,
      EvaluateTrack(
          gt, run.baseline.track, eval_options, gt_path, track_out.empty() ? video : track_out));
  return run;
}

}  // namespace nrt::cli
