#include "plugin/option_manager.h"

#include "varcal/estimation/relative_pose.h"
#include "varcal/pipeline/two_view_matching.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <iostream>
#include <set>
#include <sstream>

#include <CLI/CLI.hpp>

namespace varcal {
namespace {

// INI reader that keeps the section as a prefix of the key ("[Trivedi] sigma_px" is the option
// --Trivedi.sigma_px), which CLI11's own reader would treat as a subcommand.
class SectionPrefixedIni : public CLI::ConfigINI {
 public:
  std::vector<CLI::ConfigItem> from_config(std::istream& input) const override {
    std::vector<CLI::ConfigItem> items = CLI::ConfigINI::from_config(input);
    for (auto& item : items) {
      std::string name;
      for (const auto& parent : item.parents) name += parent + ".";
      item.name = name + item.name;
      item.parents.clear();
    }
    return items;
  }
};

template <typename T>
CLI::Option* AddOptionWithDefault(CLI::App* app,
                                  const std::string& name,
                                  T* value,
                                  const std::string& help) {
  return app->add_option("--" + name, *value, help)->capture_default_str();
}

}  // namespace

OptionManager::OptionManager(const std::string& command, const std::string& description)
    : app_(std::make_unique<CLI::App>(description, "varcal " + command)) {
  // Must precede every add_option: a repeated option takes its last value.
  app_->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app_->set_config("--project_path", "", "INI preset; options given on the command line win");
  app_->config_formatter(std::make_shared<SectionPrefixedIni>());
  // A preset holds the options of every command; each command takes the ones it knows.
  app_->allow_config_extras(CLI::config_extras_mode::ignore);
  app_->set_help_flag("-h,--help", "Print the options with their defaults and exit");
}

OptionManager::~OptionManager() = default;

void OptionManager::AddRequiredOption(const std::string& name,
                                      std::string* value,
                                      const std::string& help) {
  app_->add_option("--" + name, *value, help)->required();
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     bool* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name, int* value, const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     uint32_t* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     uint64_t* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     double* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     std::string* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help);
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     std::string* value,
                                     const std::string& help,
                                     const std::vector<std::string>& choices) {
  AddOptionWithDefault(app_.get(), name, value, help)->check(CLI::IsMember(choices));
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     std::vector<int>* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help)->delimiter(',');
}

void OptionManager::AddDefaultOption(const std::string& name,
                                     std::vector<double>* value,
                                     const std::string& help) {
  AddOptionWithDefault(app_.get(), name, value, help)->delimiter(',');
}

void OptionManager::AddRelativePoseOptions(RelativePoseOptions* options) {
  relative_pose_options_ = options;
  RansacOptions& ransac = options->ransac;
  AddDefaultOption("Ransac.max_error_px",
                   &ransac.max_error_px,
                   "Inlier threshold of the robust start (Sampson distance), pixels");
  AddDefaultOption("Ransac.confidence", &ransac.confidence, "RANSAC confidence");
  AddDefaultOption("Ransac.min_num_trials", &ransac.min_num_trials, "Fewest RANSAC trials");
  AddDefaultOption("Ransac.max_num_trials", &ransac.max_num_trials, "Most RANSAC trials");
  AddDefaultOption("Ransac.local_optimization",
                   &ransac.local_optimization,
                   "Refit every new best model on its inliers (LO-RANSAC), 0 or 1");
  AddDefaultOption("Ransac.random_seed",
                   &ransac.random_seed,
                   "Seed of the sampler (combined with each pair's id)");

  TrivediOptions& trivedi = options->trivedi;
  AddDefaultOption(
      "Trivedi.sigma_px", &trivedi.sigma_px, "Corner accuracy (standard deviation in y), pixels");
  AddDefaultOption("Trivedi.aspect_ratio",
                   &trivedi.aspect_ratio,
                   "Noise aspect ratio: sx = aspect_ratio * sigma_px");
  trivedi_minimizer_ = TrivediMinimizerToString(trivedi.minimizer);
  AddDefaultOption("Trivedi.minimizer",
                   &trivedi_minimizer_,
                   "Minimizer",
                   {"levenberg_marquardt", "nelder_mead"});
  trivedi_scaling_ = CovarianceScalingToString(trivedi.covariance_scaling);
  AddDefaultOption("Trivedi.covariance_scaling",
                   &trivedi_scaling_,
                   "Stored covariance: conservative (a priori scaled by max(1, variance "
                   "factor)), a_posteriori (scaled by the variance factor), a_priori, or "
                   "empirical (conservative, then all pairs rescaled to the corners' noise "
                   "their random halves measure, with a floor from their rotation loops and "
                   "spatial halves)",
                   {"a_posteriori", "a_priori", "conservative", "empirical"});
  AddDefaultOption(
      "Trivedi.max_iterations", &trivedi.max_iterations, "Iterations of one minimisation at most");
  AddDefaultOption("Trivedi.rogue_probability",
                   &trivedi.rogue_probability,
                   "Rogue point: error above the chi-square(1) quantile at this probability");
  AddDefaultOption("Trivedi.max_rogue_rounds",
                   &trivedi.max_rogue_rounds,
                   "Rounds of rogue-point removal at most");
  AddDefaultOption("Trivedi.min_num_matches",
                   &options->min_num_matches,
                   "Pairs with fewer matches fail (too_few_matches)");
  AddDefaultOption("Trivedi.min_num_inliers",
                   &options->min_num_inliers,
                   "Pairs with fewer inliers fail (too_few_inliers)");
  AddDefaultOption("TwoViewGeometry.multiple_models",
                   &options->detect_multiple_motions,
                   "Estimate a second pose on the matches the pose leaves out; a pair where it "
                   "has enough support fails (multiple_motions, config MULTIPLE), 0 or 1");
  AddDefaultOption("TwoViewGeometry.min_second_motion_inliers",
                   &options->min_second_motion_inliers,
                   "multiple_motions: fewest matches the second pose explains");
  AddDefaultOption("TwoViewGeometry.min_second_motion_ratio",
                   &options->min_second_motion_ratio,
                   "multiple_motions: fewest matches the second pose explains, as a fraction of "
                   "the first pose's support");
}

void OptionManager::AddHarrisOptions(HarrisOptions* options) {
  HarrisOptions& harris = *options;
  AddDefaultOption("Harris.sigma_d", &harris.sigma_d, "Derivative-of-Gaussian scale, pixels");
  AddDefaultOption("Harris.sigma_w", &harris.sigma_w, "Structure-tensor integration scale, pixels");
  AddDefaultOption("Harris.k", &harris.k, "k in det(M) - k tr(M)^2");
  AddDefaultOption("Harris.relative_threshold",
                   &harris.relative_threshold,
                   "Corner strength above this fraction of the image's strongest");
  AddDefaultOption("Harris.absolute_threshold",
                   &harris.absolute_threshold,
                   "Corner strength above this value (8-bit grey scale)");
  AddDefaultOption("Harris.nms_radius", &harris.nms_radius, "Local maxima over (2r+1)^2 pixels");
  AddDefaultOption("Harris.max_corners", &harris.max_corners, "Corners per image at most");
  AddDefaultOption("Harris.adaptive_nms",
                   &harris.adaptive_nms,
                   "Spread the corners over the image (adaptive non-maximal suppression), 0 or 1");
  AddDefaultOption("Harris.max_image_size",
                   &harris.max_image_size,
                   "Detect on a copy whose longer side is at most this, pixels (0: full size)");
  AddDefaultOption("Harris.border_margin_px",
                   &harris.border_margin_px,
                   "Drop corners closer than this to the border, pixels");
  AddDefaultOption("Harris.subpixel_radius",
                   &harris.subpixel_radius,
                   "Sub-pixel quadratic fitted over (2r+1)^2 pixels");
}

void OptionManager::AddTwoViewMatchingOptions(TwoViewMatchingOptions* options) {
  matching_options_ = options;
  AddHarrisOptions(&options->harris);

  CorrelationMatchingOptions& matching = options->matching;
  matching_measure_ = CorrelationMeasureToString(matching.measure);
  AddDefaultOption("Matching.measure",
                   &matching_measure_,
                   "Correlation: zero-mean NCC or the paper's Gaussian-weighted measure",
                   {CorrelationMeasureToString(CorrelationMeasure::kZeroMeanNCC),
                    CorrelationMeasureToString(CorrelationMeasure::kGaussianWeighted)});
  AddDefaultOption(
      "Matching.patch_radius", &matching.patch_radius, "Correlation window (2r+1)^2 pixels");
  AddDefaultOption(
      "Matching.patch_sigma_px", &matching.patch_sigma_px, "Gaussian weight of the window, pixels");
  AddDefaultOption("Matching.max_strength_asymmetry",
                   &matching.max_strength_asymmetry,
                   "eta: keep pairs with |C1 - C2| / (C1 + C2) below this");
  AddDefaultOption("Matching.min_correlation",
                   &min_correlation_,
                   "rho: keep candidates above this correlation (-1: the measure's default)");
  AddDefaultOption("Matching.ambiguity_margin",
                   &ambiguity_margin_,
                   "delta: reject if another candidate is within this of the best (-1: default)");
  AddDefaultOption("Matching.ambiguity_below_min_correlation",
                   &matching.ambiguity_below_min_correlation,
                   "Count candidates below rho (down to rho - delta) as rivals in the ambiguity "
                   "cut: fewer, more precise matches, 0 or 1");
  AddDefaultOption("Matching.max_disparity_x_px",
                   &matching.max_disparity_x_px,
                   "Search window half-width in x for the first round, pixels (0: whole image)");
  AddDefaultOption("Matching.max_disparity_y_px",
                   &matching.max_disparity_y_px,
                   "Search window half-height in y, pixels (0: whole image)");
  AddDefaultOption("Matching.disparity_offset_x_px",
                   &matching.disparity_offset_x_px,
                   "Centre of the window in x2 - x1, pixels");
  AddDefaultOption("Matching.disparity_offset_y_px",
                   &matching.disparity_offset_y_px,
                   "Centre of the window in y2 - y1, pixels");
  AddDefaultOption("Matching.image_rotations",
                   &options->image_rotations_deg,
                   "In-plane turns of the second image tried for each pair, degrees (0, 90, 180, "
                   "270), e.g. 0,180 for upside-down views: the turn with the most matches is "
                   "kept; the disparity window turns with it");
  frame_prediction_ = FramePredictionToString(options->frame_prediction);
  AddDefaultOption("Matching.frame_prediction",
                   &frame_prediction_,
                   "Predict the turn (any angle) and scale of the second image from rotation-"
                   "invariant matches and match on that window: for pairs the plain match leaves "
                   "unverified or weak, every pair, or never",
                   {FramePredictionToString(FramePrediction::kWhenWeak),
                    FramePredictionToString(FramePrediction::kAlways),
                    FramePredictionToString(FramePrediction::kNever)});
  AddDefaultOption("Matching.frame_weak_inlier_fraction",
                   &options->weak_inlier_fraction,
                   "With when_weak: a verified pair with fewer inliers than this fraction of the "
                   "corners of its smaller image is also matched on a predicted window");
  AddDefaultOption("Matching.frame_scales",
                   &options->pair_frame.scales,
                   "Scales of the second image against the first tried by the prediction");
  AddDefaultOption("Matching.frame_max_corners",
                   &options->pair_frame.max_corners,
                   "Strongest corners of each image that the prediction matches at the first "
                   "scale");
  AddDefaultOption("Matching.frame_max_corners_scaled",
                   &options->pair_frame.max_corners_scaled,
                   "Strongest corners of each image that the prediction matches at the other "
                   "scales");
  AddDefaultOption("Matching.frame_min_votes",
                   &options->pair_frame.min_votes,
                   "Matches that must agree on the turn for a prediction");
  AddDefaultOption("Matching.num_guided_rounds",
                   &options->num_guided_rounds,
                   "Rounds of matching inside the epipolar band of the estimate");
  AddDefaultOption("Matching.band_probability",
                   &options->band_probability,
                   "Probability of the epipolar band (chi-square, 1 dof)");
  AddDefaultOption("Matching.temporal",
                   &options->temporal,
                   "Keep stereo matches that close temporal loops; the pairs file lists the stereo "
                   "pairs 'left right' in time order, 0 or 1");
  AddDefaultOption("LeastSquares.enabled",
                   &options->least_squares_matching,
                   "Refine every inlier by affine least-squares matching and estimate the pose "
                   "again from the refined points with their own covariances, 0 or 1");
  AddDefaultOption("LeastSquares.floor_px",
                   &options->least_squares_floor_px,
                   "Added to each refined point's standard deviation (in quadrature), pixels: "
                   "the error the patch fit does not see");
  AddDefaultOption("LeastSquares.patch_radius",
                   &options->least_squares.patch_radius,
                   "Patch radius r of least-squares matching: (2 r + 1)^2 pixels");
  AddDefaultOption("LeastSquares.fit_affine",
                   &options->least_squares.fit_affine,
                   "Fit the affine warp of the patch (0: its start, from the neighbouring "
                   "inliers, is kept), 0 or 1");
  AddDefaultOption("LeastSquares.max_shift_px",
                   &options->least_squares.max_shift_px,
                   "A refined point farther than this from its corner is refused, pixels");
  AddDefaultOption("LeastSquares.min_correlation",
                   &options->least_squares.min_correlation,
                   "Correlation (ZNCC) of the fitted patches below this: refused");
  AddRelativePoseOptions(&options->relative_pose);
}

int OptionManager::Parse(int argc, char** argv) {
  try {
    app_->parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app_->help();
    return 0;
  } catch (const CLI::ParseError& error) {
    std::cerr << app_->get_name() << ": error: " << error.what() << " (see " << app_->get_name()
              << " -h)\n";
    return 2;
  }
  TakeOptionFailure();  // forget failures of earlier checks
  if (relative_pose_options_ != nullptr) {
    TrivediMinimizerFromString(trivedi_minimizer_, &relative_pose_options_->trivedi.minimizer);
    CovarianceScalingFromString(trivedi_scaling_,
                                &relative_pose_options_->trivedi.covariance_scaling);
    if (!relative_pose_options_->Check()) {
      std::cerr << app_->get_name() << ": error: invalid option: " << TakeOptionFailure() << "\n";
      return 2;
    }
  }
  if (matching_options_ != nullptr) {
    CorrelationMatchingOptions& matching = matching_options_->matching;
    CorrelationMeasureFromString(matching_measure_, &matching.measure);
    FramePredictionFromString(frame_prediction_, &matching_options_->frame_prediction);
    if (min_correlation_ >= 0) matching.min_correlation = min_correlation_;
    if (ambiguity_margin_ >= 0) matching.ambiguity_margin = ambiguity_margin_;
    if (!matching_options_->Check()) {
      std::cerr << app_->get_name() << ": error: invalid option: " << TakeOptionFailure() << "\n";
      return 2;
    }
  }
  return -1;
}

std::string OptionManager::AlgorithmOptions() const {
  std::vector<std::string> lines;
  for (CLI::Option* option : app_->get_options([](const CLI::Option*) { return true; })) {
    if (option->get_lnames().empty()) continue;
    const std::string name = option->get_lnames().front();
    if (name.find('.') == std::string::npos) continue;
    option->capture_default_str();  // the value as parsed
    lines.push_back(name + " = " + option->get_default_str());
  }
  std::sort(lines.begin(), lines.end());
  std::string text;
  for (const std::string& line : lines) text += line + "\n";
  return text;
}

}  // namespace varcal

namespace varcal {

std::string WriteIniPreset(const std::vector<const OptionManager*>& managers) {
  // section -> lines, in the order the options were first registered.
  std::vector<std::pair<std::string, std::vector<std::string>>> sections;
  std::set<std::string> seen;
  for (const OptionManager* manager : managers) {
    for (const CLI::Option* option : manager->app_->get_options()) {
      if (option->get_lnames().empty()) continue;
      const std::string name = option->get_lnames().front();
      if (name == "help" || name == "project_path" || !seen.insert(name).second) continue;
      const auto dot = name.find('.');
      const std::string section = dot == std::string::npos ? "" : name.substr(0, dot);
      const std::string key = dot == std::string::npos ? name : name.substr(dot + 1);
      std::string value = option->get_default_str();
      // Lists ("[1,0,0,0]") are written as the comma-separated form the command line takes.
      if (value.size() >= 2 && value.front() == '[' && value.back() == ']') {
        value = value.substr(1, value.size() - 2);
      }
      const bool commented = option->get_required() || value.empty();
      auto it = std::find_if(sections.begin(), sections.end(), [&](const auto& entry) {
        return entry.first == section;
      });
      if (it == sections.end()) it = sections.insert(sections.end(), {section, {}});
      it->second.push_back("# " + option->get_description() + "\n" + (commented ? "# " : "") + key +
                           " = " + value);
    }
  }
  std::ostringstream stream;
  stream << "# varcal preset: every option with its default (varcal project_generator).\n"
            "# Use with --project_path FILE; options given on the command line win.\n";
  // Options without a section first: CLI11 reads them before any [Section] header.
  std::stable_partition(
      sections.begin(), sections.end(), [](const auto& entry) { return entry.first.empty(); });
  for (const auto& [section, lines] : sections) {
    stream << "\n";
    if (!section.empty()) stream << "[" << section << "]\n";
    for (const auto& line : lines) stream << line << "\n";
  }
  return stream.str();
}

}  // namespace varcal
