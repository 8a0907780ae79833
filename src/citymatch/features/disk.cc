#include "citymatch/features/disk.h"

#include "citymatch/core/error.h"
#include "citymatch/features/torch_features.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {

namespace {

constexpr int kDescriptorDim = 128;

// One U-Net stage: [instance norm + PReLU] then a 5x5 convolution.
struct Stage {
  torch::Tensor prelu;  // undefined for the first down stage (no norm, no gate)
  torch::Tensor weight;
  torch::Tensor bias;
};

struct StageSpec {
  std::string prefix;  // "unet.path_down.1.1." / "unet.path_up.0.conv."
  int64_t in, out;
  bool gated;
};

const std::vector<StageSpec>& StageSpecs() {
  static const std::vector<StageSpec> specs = {
      {"unet.path_down.0.1.", 3, 16, false},
      {"unet.path_down.1.1.", 16, 32, true},
      {"unet.path_down.2.1.", 32, 64, true},
      {"unet.path_down.3.1.", 64, 64, true},
      {"unet.path_down.4.1.", 64, 64, true},
      {"unet.path_up.0.conv.", 128, 64, true},
      {"unet.path_up.1.conv.", 128, 64, true},
      {"unet.path_up.2.conv.", 96, 64, true},
      {"unet.path_up.3.conv.", 80, kDescriptorDim + 1, true}};
  return specs;
}

StateDict StripExtractorPrefix(const StateDict& weights) {
  const std::string prefix = "extractor.";
  if (weights.count("unet.path_down.0.1.3.weight")) return weights;
  StateDict out;
  for (const auto& [name, t] : weights) {
    if (name.compare(0, prefix.size(), prefix) == 0) out[name.substr(prefix.size())] = t;
  }
  return out.empty() ? weights : out;
}

}  // namespace

const ParameterShapes& Disk::OfficialParameters() {
  static const ParameterShapes shapes = [] {
    ParameterShapes s;
    for (const StageSpec& st : StageSpecs()) {
      // Sequential(norm, PReLU, dropout, conv): index 1 is the PReLU, 3 the conv.
      if (st.gated) s.push_back({st.prefix + "1.weight", {st.in}});
      s.push_back({st.prefix + "3.weight", {st.out, st.in, 5, 5}});
      s.push_back({st.prefix + "3.bias", {st.out}});
    }
    return s;
  }();
  return shapes;
}

struct Disk::Net {
  std::vector<Stage> stages;  // 5 down, 4 up
};

Disk::Disk(const StateDict& weights_in, const DiskOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  if (options_.nms_window < 1 || options_.nms_window % 2 != 1) {
    ThrowError("DISK: nms_window must be odd, got " + std::to_string(options_.nms_window));
  }
  const StateDict weights = StripExtractorPrefix(weights_in);
  internal::CheckParameters(weights, "DISK", OfficialParameters());
  for (const StageSpec& st : StageSpecs()) {
    Stage s;
    if (st.gated) {
      s.prelu = internal::TakeParameter(weights, "DISK", st.prefix + "1.weight", {st.in}, false);
    }
    s.weight = internal::TakeParameter(weights, "DISK", st.prefix + "3.weight",
                                       {st.out, st.in, 5, 5}, options_.channels_last);
    s.bias = internal::TakeParameter(weights, "DISK", st.prefix + "3.bias", {st.out}, false);
    net_->stages.push_back(std::move(s));
  }
}

Disk::~Disk() = default;

namespace {

torch::Tensor RunStage(torch::Tensor x, const Stage& s) {
  if (s.prelu.defined()) {
    x = torch::instance_norm(x, {}, {}, {}, {}, /*use_input_stats=*/true, 0.1, 1e-5,
                             /*cudnn_enabled=*/false);
    x = torch::prelu(x, s.prelu);
  }
  return torch::conv2d(x, s.weight, s.bias, 1, 2);
}

}  // namespace

Features Disk::Extract(const cv::Mat& rgb) const {
  if (rgb.empty() || rgb.type() != CV_32FC3) {
    ThrowError("DISK: Extract expects a non-empty CV_32FC3 RGB image");
  }
  c10::InferenceMode inference;
  const int64_t h = rgb.rows, w = rgb.cols;
  cv::Mat input = rgb.isContinuous() ? rgb : rgb.clone();
  // HWC bytes viewed as NCHW: a channels-last tensor without a copy.
  torch::Tensor x =
      torch::from_blob(input.data, {1, h, w, 3}, torch::kFloat32).permute({0, 3, 1, 2});
  x = options_.channels_last ? x.contiguous(at::MemoryFormat::ChannelsLast) : x.contiguous();
  if (options_.pad_to_16) {
    const int64_t ph = h % 16 ? 16 - h % 16 : 0;
    const int64_t pw = w % 16 ? 16 - w % 16 : 0;
    if (ph || pw) x = torch::constant_pad_nd(x, {0, pw, 0, ph}, 0.0);
  }
  if (x.size(2) % 16 || x.size(3) % 16) {
    ThrowError("DISK: image size " + std::to_string(w) + "x" + std::to_string(h) +
               " is not a multiple of 16 and padding is off");
  }

  const std::vector<Stage>& S = net_->stages;
  std::vector<torch::Tensor> down;  // outputs of the 5 down stages
  down.push_back(RunStage(x, S[0]));
  for (int i = 1; i < 5; ++i) down.push_back(RunStage(torch::avg_pool2d(down.back(), 2), S[i]));
  torch::Tensor bottom = down[4];
  for (int j = 0; j < 4; ++j) {
    const torch::Tensor& horizontal = down[3 - j];
    const torch::Tensor up = torch::upsample_bilinear2d(
        bottom, {bottom.size(2) * 2, bottom.size(3) * 2}, /*align_corners=*/false, 2.0, 2.0);
    bottom = RunStage(torch::cat({up, horizontal}, 1), S[5 + j]);
  }
  const torch::Tensor out = bottom.contiguous();
  const torch::Tensor descriptors =
      out[0].slice(0, 0, kDescriptorDim).slice(1, 0, h).slice(2, 0, w);
  const torch::Tensor heat = out[0][kDescriptorDim].slice(0, 0, h).slice(1, 0, w).contiguous();

  // NMS: a pixel survives when it is the arg-max of its window.
  const int64_t win = options_.nms_window;
  auto pooled =
      torch::max_pool2d_with_indices(heat.unsqueeze(0), {win, win}, {1, 1}, {win / 2, win / 2});
  const torch::Tensor coords = torch::arange(h * w, torch::kLong).reshape({1, h, w});
  const torch::Tensor nms = (std::get<1>(pooled) == coords)
                                .logical_and(heat.unsqueeze(0) > options_.detection_threshold)[0];
  torch::Tensor yx = nms.nonzero();
  torch::Tensor logp = heat.masked_select(nms);
  if (options_.max_keypoints > 0 && logp.numel() > 0) {
    // kornia's cut: keep the logits strictly above the (n+1)-th largest (with
    // fewer detections, above the smallest), in raster order, at most n.
    const int64_t n = options_.max_keypoints;
    const int64_t kth = std::min<int64_t>(n + 1, logp.numel());
    const torch::Tensor minus_threshold = std::get<0>(torch::kthvalue(-logp, kth));
    const torch::Tensor keep = logp > -minus_threshold;
    yx = yx.index({keep}).slice(0, 0, n);
    logp = logp.masked_select(keep).slice(0, 0, n);
  }
  const torch::Tensor y = yx.select(1, 0), xcol = yx.select(1, 1);
  torch::Tensor desc = descriptors.index({torch::indexing::Slice(), y, xcol}).t();
  desc = internal::L2Normalize(desc, -1);
  const torch::Tensor xy = yx.flip({1}).to(torch::kFloat32);
  return internal::ToFeatures(xy, logp, desc, static_cast<int>(w), static_cast<int>(h));
}

}  // namespace citymatch
