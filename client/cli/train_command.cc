// fisherposer train: train a FisherPoser variant on preprocessed motion caches.
#include <boost/program_options.hpp>
#include <torch/torch.h>

#include <filesystem>
#include <iostream>

#include "client/cli/command.h"
#include "client/cli/options.h"
#include "model/torch_threads.h"
#include "model/trainer.h"

namespace fisherposer::cli {
namespace po = boost::program_options;

int RunTrain(int argc, char** argv) {
  std::vector<std::string> data;
  std::string variant, state, out;
  double val_fraction = 0.1, budget_min = 0;
  int threads = 0;
  uint64_t split_seed = 2026;
  TrainOptions o;
  po::options_description opts("fisherposer train --data CACHE... --state FILE [options]");
  opts.add_options()("help,h", "show this help")(
      "data", po::value(&data)->multitoken()->required(), "motion caches from 'fisherposer retarget'")(
      "state", po::value(&o.state_path)->required(), "training state file: resumed when it exists")(
      "out", po::value(&o.model_path)->default_value(""), "deployable checkpoint written at each validation")(
      "variant", po::value(&variant)->default_value("full"), "ar, ar-gaussian, fisher, fisher-part or full")(
      "batch", po::value(&o.batch)->default_value(128), "clips per step")(
      "epochs", po::value(&o.epochs)->default_value(100), "schedule length in epochs (train frames / (T x batch) steps each)")(
      "max-steps", po::value(&o.max_steps)->default_value(0), "schedule length in steps instead (> 0)")(
      "lr", po::value(&o.learning_rate)->default_value(3e-4), "peak learning rate (AdamW)")(
      "weight-decay", po::value(&o.weight_decay)->default_value(1e-4), "AdamW weight decay")(
      "warmup-epochs", po::value(&o.warmup_epochs)->default_value(5), "linear warm-up, then cosine decay")(
      "clip-frames", po::value(&o.sample.frames)->default_value(40), "T, frames per training clip")(
      "history-noise-deg", po::value(&o.sample.history_noise_deg)->default_value(2.0),
      "std. dev. of random rotations added to the ground-truth pose history")(
      "self-feed", po::value(&o.self_feed_probability)->default_value(0.5),
      "scheduled sampling: final probability that a frame's history is the model's own prediction")(
      "session-start", po::value(&o.sample.session_start_probability)->default_value(0.1),
      "fraction of clips that start a session (rest-pose history, zero velocity)")(
      "tracker-noise-m", po::value(&o.sample.realism_options.position_noise_m)->default_value(0.0),
      "realism: tracker position noise (m)")(
      "rotation-noise-deg", po::value(&o.sample.realism_options.rotation_noise_deg)->default_value(0.0),
      "realism: tracker rotation noise (deg)")(
      "dropouts-per-minute", po::value(&o.sample.realism_options.dropouts_per_minute)->default_value(0.0),
      "realism: tracking losses per device and minute")(
      "val-fraction", po::value(&val_fraction)->default_value(0.1), "clips held out for validation (by file)")(
      "split-seed", po::value(&split_seed)->default_value(2026), "seed of the train/validation split")(
      "seed", po::value(&o.seed)->default_value(1), "training seed")(
      "validate-every", po::value(&o.validate_every)->default_value(200), "steps between validations")(
      "log-every", po::value(&o.log_every)->default_value(10), "steps between progress lines")(
      "time-budget-min", po::value(&budget_min)->default_value(0), "stop and save after this many minutes (0 = none)")(
      "device", po::value(&o.device)->default_value("cpu"), "cpu or cuda")(
      "threads", po::value(&threads)->default_value(0), "CPU threads (0 = one per core)");
  if (!ParseOptions(argc, argv, opts)) return 0;
  ConfigureTorchThreads(threads);
  o.model.variant = ParseVariant(variant);
  const auto& r = o.sample.realism_options;
  o.sample.realism = r.position_noise_m > 0 || r.rotation_noise_deg > 0 || r.dropouts_per_minute > 0;
  o.time_budget_seconds = budget_min * 60;

  std::vector<SmplMotion> train_clips, val_clips;
  for (const auto& path : data) {
    for (auto& clip : LoadMotionCache(path)) {
      (IsValidationClip(clip.name, split_seed, val_fraction) ? val_clips : train_clips).push_back(std::move(clip));
    }
  }
  std::cout << "split (seed " << split_seed << ", " << val_fraction << " by file): " << train_clips.size()
            << " train clips, " << val_clips.size() << " validation clips" << std::endl;
  const TrainingSet train(std::move(train_clips), o.sample.frames), val(std::move(val_clips), o.sample.frames);
  const auto summary = Train(o, train, val, [](const std::string& line) { std::cout << line << std::endl; });
  std::cout << (summary.finished ? "finished" : "paused") << " at step " << summary.step << "/" << summary.total_steps
            << " after " << summary.wall_seconds / 60.0 << " min" << std::endl;
  return 0;
}

}  // namespace fisherposer::cli
