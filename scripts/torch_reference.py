#!/usr/bin/env python3
"""A PyTorch twin of recoat's ReCoAt network, for a side-by-side speed comparison on the CPU.

The network is the paper's (Huang et al., "ReCoAt", §III-C to §III-E) as recoat builds it in
`src/model/*.rs`, read from the same training config (`configs/vehicle.toml` by default: its
`[model]`, `[loss]` and `[optimizer]` sections), with the same layers, widths, initialisers,
loss and optimiser (Nadam), so that a difference in time is a difference between the two
frameworks and not between two networks. The inputs are those of `benches/model.rs`'s `batch()`:
the same shapes, uniform random values in the same ranges, every neighbour, path and step present.

It measures, with `torch.set_num_threads(N)` (N: every core this process may use, as recoat's flex
backend's rayon pool does), the inference forward (eval mode under `torch.no_grad()`) and one
training step (forward, loss, backward, Nadam step) at each batch size: the median of several
timed runs after untimed warm-up runs; and the prediction forward (what=predict: eval mode with the
batch norms folded into the convolutions, as recoat's predictor runs it, under
`torch.inference_mode()`). PyTorch's OpenMP threads follow the environment: on a
busy machine OMP_WAIT_POLICY=PASSIVE (idle threads sleep instead of spinning) makes it faster,
which compare-torch.sh measures too. It prints lines in the format of
`benches/torch_compare.rs` (recoat's side), which `scripts/compare-torch.sh` puts side by side:

    params side=torch trainable=N with_bn_running_stats=N
    result side=torch what=forward batch=8 median_ms=... min_ms=... max_ms=... runs=3 threads=2

Needs only `torch` (PyPI's wheel); `--layers` also prints the per-layer parameter table in the
layout of `recoat model --config ...`.
"""

import argparse
import math
import os
import statistics
import sys
import time
import tomllib
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

# recoat::features: 10 history steps of (x, y, vx, vy, heading), up to 10 neighbours, up to 4
# candidate centrelines of 20 points, 16 future points (8 s at 2 Hz), 240x240 RGB rasters.
HISTORY_STEPS = 10
STATE_DIM = 5
MAX_NEIGHBORS = 10
MAX_PATHS = 4
PATH_POINTS = 20
FUTURE_POINTS = 16
IMAGE_SIZE = 240
# Index of the heading in a state: positions and velocities are scaled, the heading is not.
HEADING = 4
# recoat's attention zeroes weights below this: their subnormal products slow the CPU down.
NEGLIGIBLE_WEIGHT = 1e-12
# recoat's loss offsets squared distances by this before the square root (its gradient at 0).
SQUARED_DISTANCE_EPSILON = 1e-12


# --- Initialisers: Keras's defaults, which the paper keeps and recoat's src/model/init.rs copies.


def glorot_uniform_(tensor, fan_in, fan_out):
    """U(-l, l) with l = sqrt(6 / (fan_in + fan_out)), Keras's glorot_uniform."""
    limit = math.sqrt(6.0 / (fan_in + fan_out))
    with torch.no_grad():
        return tensor.uniform_(-limit, limit)


def keras_linear(d_in, d_out):
    """recoat's init::dense: Glorot-uniform kernel, zero bias."""
    layer = nn.Linear(d_in, d_out)
    nn.init.xavier_uniform_(layer.weight)  # fans (d_in, d_out), as Keras's
    nn.init.zeros_(layer.bias)
    return layer


def keras_conv1d(d_in, d_out, kernel):
    """recoat's init::conv1d with "same" padding: fans count kernel positions, as in Keras."""
    conv = nn.Conv1d(d_in, d_out, kernel, padding="same")
    nn.init.xavier_uniform_(conv.weight)
    nn.init.zeros_(conv.bias)
    return conv


def conv_padding(kernel, stride):
    """recoat's backbone::padding: torchvision's kernel // 2 for its odd kernels, none for a patch
    embedding whose kernel equals its stride."""
    return (max(kernel - stride, 0) + 1) // 2


def keras_conv2d(d_in, d_out, kernel, stride):
    """recoat's backbone::conv: bias-free (a batch norm follows), Glorot-uniform kernel."""
    pad = conv_padding(kernel, stride)
    conv = nn.Conv2d(d_in, d_out, kernel, stride=stride, padding=pad, bias=False)
    nn.init.xavier_uniform_(conv.weight)
    return conv


def keras_batch_norm(channels, cfg):
    """Keras's momentum is the share of the running statistics kept (0.99); PyTorch's, like
    Burn's, is the weight of the new batch (0.01). Epsilon 1.001e-5, as Keras's ResNet50."""
    return nn.BatchNorm2d(
        channels, eps=cfg["batch_norm_epsilon"], momentum=1.0 - cfg["batch_norm_momentum"]
    )


# --- Dense layers (src/model/dense.rs) and the per-mode layers of the decoders (decoder.rs).


class Dense(nn.Module):
    """The paper's hidden dense layer (§III-E): linear, ELU, dropout."""

    def __init__(self, d_in, d_out, dropout):
        super().__init__()
        self.linear = keras_linear(d_in, d_out)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x):
        return self.dropout(F.elu(self.linear(x)))


class ModeLinear(nn.Module):
    """One linear layer per decoder, stored stacked [modes, d_in, d_out] and applied as one
    batched product, as recoat's ModeLinear: the six decoders' own weights in one operation."""

    def __init__(self, modes, d_in, d_out, fans=None):
        super().__init__()
        fan_in, fan_out = fans or (d_in, d_out)
        weight = glorot_uniform_(torch.empty(modes, d_in, d_out), fan_in, fan_out)
        self.weight = nn.Parameter(weight)
        self.bias = nn.Parameter(torch.zeros(modes, d_out))

    def forward(self, x):  # x: [modes, batch, d_in]
        return torch.baddbmm(self.bias.unsqueeze(1), x, self.weight)


class ModeDense(nn.Module):
    """A hidden layer of every decoder: ModeLinear, ELU, dropout."""

    def __init__(self, modes, d_in, d_out, dropout):
        super().__init__()
        self.linear = ModeLinear(modes, d_in, d_out)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x):
        return self.dropout(F.elu(self.linear(x)))


def mode_stack(modes, d_in, widths, dropout):
    dims = [d_in, *widths]
    return nn.Sequential(*(ModeDense(modes, a, b, dropout) for a, b in zip(dims, dims[1:])))


# --- Trajectory encoder (encoder.rs, lstm.rs): Conv1d over time, then an LSTM.


class TrajectoryEncoder(nn.Module):
    """§III-C: "a 1D convolutional layer and an LSTM layer". Invalid steps are zeroed and a
    validity channel appended (state_dim + 1 inputs); the convolution has no activation (the
    TensorFlow default); the LSTM's last hidden state is the encoding.

    recoat writes its own LSTM in Keras's layout (one bias of 4 units, gates i, f, c, o); here
    PyTorch's nn.LSTM (same gate order i, f, g, o) computes the same function: its second bias
    (bias_hh) is held at zero and frozen, so the trainable parameters are recoat's one for one,
    and the CPU gets PyTorch's own fused LSTM kernel, as a PyTorch user would write it."""

    def __init__(self, cfg):
        super().__init__()
        units = cfg["d_output"]
        self.conv = keras_conv1d(cfg["state_dim"] + 1, cfg["conv_channels"], cfg["kernel_size"])
        self.lstm = nn.LSTM(cfg["conv_channels"], units, batch_first=True)
        with torch.no_grad():
            # Keras: input kernel Glorot-uniform over its 4 units outputs (PyTorch's [4 units,
            # d_in] has those fans), recurrent kernel orthogonal, bias zero but the forget
            # gate's ones (unit_forget_bias).
            nn.init.xavier_uniform_(self.lstm.weight_ih_l0)
            nn.init.orthogonal_(self.lstm.weight_hh_l0)
            self.lstm.bias_ih_l0.zero_()
            self.lstm.bias_ih_l0[units : 2 * units] = 1.0
            self.lstm.bias_hh_l0.zero_()
        self.lstm.bias_hh_l0.requires_grad_(False)

    def forward(self, states, step_mask):  # [rows, steps, state_dim], [rows, steps]
        mask = step_mask.unsqueeze(2)
        steps = torch.cat([states * mask, mask], dim=2)
        features = self.conv(steps.transpose(1, 2)).transpose(1, 2)
        _, (hidden, _) = self.lstm(features)
        return hidden[-1]


# --- Environment encoder (backbone.rs): torchvision's ResNet v1.5 layout, pooled, dense to 128.


class Block(nn.Module):
    """Basic (two 3x3) or bottleneck (1x1, 3x3 with the stride, 1x1 four times wider) block."""

    def __init__(self, kind, d_in, width, stride, cfg):
        super().__init__()
        expansion = 4 if kind == "Bottleneck" else 1
        d_out = width * expansion
        self.bottleneck = kind == "Bottleneck"
        if self.bottleneck:
            self.conv1 = keras_conv2d(d_in, width, 1, 1)
            self.conv2 = keras_conv2d(width, width, 3, stride)
            self.conv3 = keras_conv2d(width, d_out, 1, 1)
            self.bn3 = keras_batch_norm(d_out, cfg)
        else:
            self.conv1 = keras_conv2d(d_in, width, 3, stride)
            self.conv2 = keras_conv2d(width, width, 3, 1)
        self.bn1 = keras_batch_norm(width, cfg)
        self.bn2 = keras_batch_norm(width, cfg)
        self.downsample = None
        if stride != 1 or d_in != d_out:
            self.downsample = nn.Sequential(
                keras_conv2d(d_in, d_out, 1, stride), keras_batch_norm(d_out, cfg)
            )

    def forward(self, x):
        shortcut = x if self.downsample is None else self.downsample(x)
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        if self.bottleneck:
            y = self.bn3(self.conv3(F.relu(y)))
        return F.relu(y + shortcut)


class ResNet(nn.Module):
    """§III-C: "a ResNet50 encoder, which outputs a 2048-dimension feature vector, followed by a
    fully connected layer to reduce its dimension to 128". The stem's input pooling happens when
    recoat builds an example, not in the network: the input is already 240 / input_pool wide."""

    def __init__(self, cfg):
        super().__init__()
        kind, base, stem = cfg["block"], cfg["base_width"], cfg["stem"]
        if kind not in ("Basic", "Bottleneck"):
            raise ValueError(f"unknown block {kind}")
        expansion = 4 if kind == "Bottleneck" else 1
        self.stem_conv = keras_conv2d(3, base, stem["kernel_size"], stem["stride"])
        self.stem_norm = keras_batch_norm(base, cfg)
        self.max_pool = nn.MaxPool2d(3, stride=2, padding=1) if stem["max_pool"] else None
        stages, channels = [], base
        for stage, num_blocks in enumerate(cfg["layers"]):
            width = base << stage
            blocks = []
            for index in range(num_blocks):
                stride = 2 if stage > 0 and index == 0 else 1
                blocks.append(Block(kind, channels, width, stride, cfg))
                channels = width * expansion
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.ModuleList(stages)
        self.flatten = cfg["pooling"] == "Flatten"
        if cfg["pooling"] not in ("GlobalAverage", "Flatten"):
            raise ValueError(f"unknown pooling {cfg['pooling']}")
        d_pooled = channels
        if self.flatten:
            side = self.feature_side(cfg)
            d_pooled = channels * side * side
        self.projection = Dense(d_pooled, cfg["d_output"], cfg["dropout"])

    @staticmethod
    def feature_side(cfg):
        """ResNetConfig::feature_shapes: the last stage's side for the 240-pixel raster."""
        stem = cfg["stem"]
        k, s = stem["kernel_size"], stem["stride"]
        size = IMAGE_SIZE // max(stem["input_pool"], 1)
        size = (size + 2 * conv_padding(k, s) - k) // s + 1
        if stem["max_pool"]:
            size = -(-size // 2)
        for _ in cfg["layers"][1:]:
            size = -(-size // 2)
        return size

    def stem(self, images):
        x = F.relu(self.stem_norm(self.stem_conv(images)))
        return x if self.max_pool is None else self.max_pool(x)

    def forward(self, images):
        x = self.stem(images)
        for stage in self.stages:
            x = stage(x)
        pooled = x.flatten(1) if self.flatten else x.mean(dim=(2, 3))
        return self.projection(pooled)


def fold_batch_norms(resnet):
    """ResNet::folded (backbone.rs): each eval-mode batch norm folded into the convolution before
    it (torch's fuse_conv_bn_eval: scaled weights and a bias), the norm replaced by the identity,
    as recoat's predictor runs the network. Only for a network in eval mode."""
    fuse = torch.nn.utils.fusion.fuse_conv_bn_eval
    resnet.stem_conv = fuse(resnet.stem_conv, resnet.stem_norm)
    resnet.stem_norm = nn.Identity()
    for stage in resnet.stages:
        for block in stage:
            names = [("conv1", "bn1"), ("conv2", "bn2")]
            if block.bottleneck:
                names.append(("conv3", "bn3"))
            for conv, norm in names:
                setattr(block, conv, fuse(getattr(block, conv), getattr(block, norm)))
                setattr(block, norm, nn.Identity())
            if block.downsample is not None:
                block.downsample = fuse(block.downsample[0], block.downsample[1])
    return resnet


# --- Distance attention (attention.rs, §III-C equations 2-4): no parameters.


def distance_attention(query, keys, values, mask, cfg):
    """beta_i = softmax_i(alpha / |key_i - query|) with padding slots given a score of -1e9 and
    then a weight of zero, distances clamped at min_distance; out = sum_i beta_i value_i."""
    distances = (keys - query.unsqueeze(1)).square().sum(2).sqrt().clamp_min(cfg["min_distance"])
    scores = (cfg["alpha"] / distances).masked_fill(mask <= 0, cfg["padding_score"])
    weights = torch.softmax(scores, dim=1) * mask
    weights = weights.masked_fill(weights < NEGLIGIBLE_WEIGHT, 0.0)
    return torch.bmm(weights.unsqueeze(1), values).squeeze(1)


# --- Path encoder (path.rs): the paper gives no detail; recoat's design, copied.


class PathEncoder(nn.Module):
    """Two Conv1d along each centreline (shared by all paths), ELU each, max over the points,
    then max over the valid paths; zeros for a sample without paths."""

    def __init__(self, cfg):
        super().__init__()
        k = cfg["kernel_size"]
        self.point_conv = keras_conv1d(2, cfg["hidden_channels"], k)
        self.feature_conv = keras_conv1d(cfg["hidden_channels"], cfg["d_output"], k)

    def forward(self, paths, path_mask):  # [batch, paths, points, 2], [batch, paths]
        batch, num_paths, points, coords = paths.shape
        x = paths.reshape(batch * num_paths, points, coords).transpose(1, 2)
        x = F.elu(self.feature_conv(F.elu(self.point_conv(x))))
        per_path = x.amax(dim=2).reshape(batch, num_paths, -1)
        invalid = (path_mask <= 0).unsqueeze(2)
        pooled = per_path.masked_fill(invalid, torch.finfo(per_path.dtype).min).amax(dim=1)
        return pooled * path_mask.amax(dim=1, keepdim=True)


# --- Fusion and the six decoders with their scores (decoder.rs, §III-C).


class MultiModalDecoder(nn.Module):
    """Shared dense layers over the concatenated features, then per mode: dense layers, the x and
    y output layers (side by side: 2 x 16 outputs, each with its own fans), and a scoring part
    conditioned on the fused features and an encoding of the mode's own trajectory, which it
    sees detached: only the winner-take-all loss trains a regression part (§III-C)."""

    def __init__(self, cfg, d_input):
        super().__init__()
        modes, points, dropout = cfg["num_modes"], cfg["future_points"], cfg["dropout"]
        self.modes, self.points = modes, points
        dims = [d_input, *cfg["fusion_widths"]]
        self.fusion = nn.Sequential(*(Dense(a, b, dropout) for a, b in zip(dims, dims[1:])))
        d_fused = dims[-1]
        self.regression = mode_stack(modes, d_fused, cfg["regression_widths"], dropout)
        d_regression = ([d_fused, *cfg["regression_widths"]])[-1]
        self.trajectory_heads = ModeLinear(
            modes, d_regression, 2 * points, fans=(d_regression, points)
        )
        self.trajectory_encoder = mode_stack(
            modes, 2 * points, [cfg["d_trajectory_encoding"]], dropout
        )
        d_score_input = d_fused + cfg["d_trajectory_encoding"]
        self.score_layers = mode_stack(modes, d_score_input, cfg["score_widths"], dropout)
        d_score = ([d_score_input, *cfg["score_widths"]])[-1]
        self.score_head = ModeLinear(modes, d_score, 1)

    def forward(self, features):
        fused = self.fusion(features)
        batch = fused.shape[0]
        shared = fused.unsqueeze(0).expand(self.modes, batch, fused.shape[1])
        xy = self.trajectory_heads(self.regression(shared))  # [modes, batch, 2 points]
        trajectories = xy.reshape(self.modes, batch, 2, self.points).permute(1, 0, 3, 2)
        encoding = self.trajectory_encoder(xy.detach())
        score_input = torch.cat([shared, encoding], dim=2)
        logits = self.score_head(self.score_layers(score_input)).reshape(self.modes, batch).t()
        return trajectories, logits


class ReCoAt(nn.Module):
    """recoat's ReCoAt (mod.rs): target encoder, ResNet over the raster, a second trajectory
    encoder shared by the neighbours pooled by the distance attention, the path encoder; the
    four 128-feature vectors concatenated in that order feed the decoders."""

    def __init__(self, cfg):
        super().__init__()
        self.distance_scale = cfg["distance_scale"]
        self.attention = cfg["attention"]
        self.target_encoder = TrajectoryEncoder(cfg["target_encoder"])
        d_features = cfg["target_encoder"]["d_output"]
        self.backbone = self.neighbor_encoder = self.path_encoder = None
        if cfg["use_image"]:
            self.backbone = ResNet(cfg["backbone"])
            d_features += cfg["backbone"]["d_output"]
        if cfg["use_interaction"]:
            self.neighbor_encoder = TrajectoryEncoder(cfg["neighbor_encoder"])
            d_features += cfg["neighbor_encoder"]["d_output"]
        if cfg["use_paths"]:
            self.path_encoder = PathEncoder(cfg["path_encoder"])
            d_features += cfg["path_encoder"]["d_output"]
        self.decoder = MultiModalDecoder(cfg["decoder"], d_features)
        # Positions and velocities enter the encoders in units of distance_scale metres.
        scales = [1.0 / self.distance_scale] * HEADING + [1.0] * (STATE_DIM - HEADING)
        self.register_buffer("state_scales", torch.tensor(scales), persistent=False)

    def forward(self, x):
        history = x["history"]
        batch, steps, state_dim = history.shape
        features = [self.target_encoder(history * self.state_scales, x["history_mask"])]
        if self.backbone is not None:
            features.append(self.backbone(x["images"]))
        if self.neighbor_encoder is not None:
            neighbors = x["neighbors"].shape[1]
            states = x["neighbors"].reshape(batch * neighbors, steps, state_dim)
            # No per-step mask for neighbours in recoat's input: a step of all zeros is missing.
            step_mask = (states.abs().sum(2) > 0).float().reshape(batch, neighbors, steps)
            step_mask = step_mask * x["neighbor_mask"].unsqueeze(2)
            encodings = self.neighbor_encoder(
                states * self.state_scales, step_mask.reshape(batch * neighbors, steps)
            ).reshape(batch, neighbors, -1)
            keys = states[:, steps - 1, 0:2].reshape(batch, neighbors, 2)
            query = history[:, steps - 1, 0:2]
            features.append(
                distance_attention(query, keys, encodings, x["neighbor_mask"], self.attention)
            )
        if self.path_encoder is not None:
            features.append(self.path_encoder(x["paths"] / self.distance_scale, x["path_mask"]))
        trajectories, logits = self.decoder(torch.cat(features, dim=1))
        return trajectories * self.distance_scale, logits, torch.softmax(logits, dim=1)


# --- The loss (loss.rs, §III-D equations 5-9).


def recoat_loss(trajectories, logits, target, cfg):
    """score + lambda * trajectory (lambda = 0.2), recoat's readings of the paper:

    - trajectory: the winning mode's (lowest error, chosen without gradient) mean over the valid
      steps of w_t^v * Euclidean error, w_t = 0.5 t with t in seconds, w^v = max(1, 4 - 0.2 v);
    - score: the cross-entropy of the logits against softmax(-distance between each mode's point
      and the truth at the last valid step), a constant target (detached);
    - both averaged over the samples with at least one valid future point."""
    batch, modes, points, _ = trajectories.shape
    mask = target["future_mask"]
    step_numbers = torch.arange(1, points + 1, dtype=trajectories.dtype)
    time_weights = step_numbers * (cfg["seconds_per_point"] * cfg["time_weight_per_second"])
    speed_weights = cfg["speed_weight_intercept"] - cfg["speed_weight_slope"] * target["speed"]
    speed_weights = speed_weights.clamp_min(cfg["speed_weight_floor"])
    step_weights = speed_weights[:, None] * time_weights[None, :] * mask
    valid_steps = mask.sum(1)
    sample_weights = (valid_steps > 0).float()
    valid_samples = sample_weights.sum().clamp_min(1.0)

    future = target["future"]
    squared = (trajectories - future.unsqueeze(1)).square().sum(3)
    errors = (squared + SQUARED_DISTANCE_EPSILON).sqrt()
    mode_errors = (errors * step_weights.unsqueeze(1)).sum(2) / valid_steps.clamp_min(1.0)[:, None]
    winners = F.one_hot(mode_errors.detach().argmin(1), modes).float()
    trajectory = ((mode_errors * winners).sum(1) * sample_weights).sum() / valid_samples

    last_valid = F.one_hot((mask * step_numbers[None, :]).argmax(1), points).float()
    predicted_ends = (trajectories.detach() * last_valid[:, None, :, None]).sum(2)
    true_ends = (future * last_valid[:, :, None]).sum(1)[:, None, :]
    end_distances = (predicted_ends - true_ends).square().sum(2).sqrt()
    target_distribution = torch.softmax(-end_distances, dim=1).detach()
    cross_entropy = -(target_distribution * torch.log_softmax(logits, dim=1)).sum(1)
    score = (cross_entropy * sample_weights).sum() / valid_samples
    return score + cfg["trajectory_weight"] * trajectory


# --- Inputs, parameter counts, timing.


def uniform(shape, low, high):
    return torch.rand(shape) * (high - low) + low


def batch(size, image_side):
    """benches/model.rs's batch(): realistic ranges (metres, m/s), everything present."""
    inputs = {
        "images": uniform((size, 3, image_side, image_side), 0.0, 1.0),
        "history": uniform((size, HISTORY_STEPS, STATE_DIM), -10.0, 10.0),
        "history_mask": torch.ones(size, HISTORY_STEPS),
        "neighbors": uniform((size, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM), -30.0, 30.0),
        "neighbor_mask": torch.ones(size, MAX_NEIGHBORS),
        "paths": uniform((size, MAX_PATHS, PATH_POINTS, 2), -80.0, 80.0),
        "path_mask": torch.ones(size, MAX_PATHS),
    }
    target = {
        "future": uniform((size, FUTURE_POINTS, 2), -50.0, 50.0),
        "future_mask": torch.ones(size, FUTURE_POINTS),
        "speed": uniform((size,), 0.0, 15.0),
    }
    return inputs, target


def trainable(module):
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def burn_style(module):
    """What Burn's num_params (and so `recoat model`) counts: the trainable parameters and the
    batch norms' running means and variances, which PyTorch keeps as buffers."""
    running = sum(
        b.numel()
        for name, b in module.named_buffers()
        if name.endswith(("running_mean", "running_var"))
    )
    return trainable(module) + running


def layer_table(model, cfg):
    """The rows of recoat's layer_table (mod.rs), counted the Burn way, to diff by eye against
    `recoat model --config ...`."""
    rows = [("target_encoder", model.target_encoder)]
    if model.backbone is not None:
        b = model.backbone
        rows.append(("backbone.stem", nn.ModuleList([b.stem_conv, b.stem_norm])))
        rows += [(f"backbone.stages.{i}", s) for i, s in enumerate(b.stages)]
        rows.append(("backbone.projection", b.projection))
    if model.neighbor_encoder is not None:
        rows.append(("neighbor_encoder", model.neighbor_encoder))
    if model.path_encoder is not None:
        rows.append(("path_encoder", model.path_encoder))
    d = model.decoder
    rows += [(f"decoder.fusion.{i}", layer) for i, layer in enumerate(d.fusion)]
    decoders = nn.ModuleList(
        [d.regression, d.trajectory_heads, d.trajectory_encoder, d.score_layers, d.score_head]
    )
    rows.append((f"decoder.decoders (x{cfg['decoder']['num_modes']})", decoders))
    width = max(len(name) for name, _ in rows)
    for name, module in rows:
        print(f"layer side=torch {name:{width}}  {burn_style(module):>12}")


def measure(label, what, size, warmup, runs, threads, step):
    # A GPU runs asynchronously: a step is done when the device has finished it.
    sync = torch.cuda.synchronize if torch.cuda.is_initialized() else (lambda: None)
    for _ in range(warmup):
        step()
        sync()
    times = []
    for _ in range(runs):
        started = time.perf_counter()
        step()
        sync()
        times.append((time.perf_counter() - started) * 1e3)
    print(
        f"result side={label} what={what} batch={size} median_ms={statistics.median(times):.1f} "
        f"min_ms={min(times):.1f} max_ms={max(times):.1f} runs={runs} threads={threads}",
        flush=True,
    )


def main():
    repo = Path(__file__).resolve().parent.parent
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=repo / "configs" / "vehicle.toml")
    parser.add_argument("--batches", default="8,32", help="comma-separated batch sizes")
    parser.add_argument("--runs", type=int, default=3, help="timed runs per figure")
    parser.add_argument("--warmup", type=int, default=1, help="untimed runs before them")
    parser.add_argument(
        "--threads",
        type=int,
        default=int(os.environ.get("RECOAT_TORCH_THREADS", 0)) or len(os.sched_getaffinity(0)),
        help="intra-op threads (default: every core this process may use, as flex's rayon pool)",
    )
    parser.add_argument("--layers", action="store_true", help="print the per-layer parameter table")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--label", default="torch", help="the side= of the printed lines")
    parser.add_argument(
        "--device", default="cpu", help="cpu, or cuda (scripts/gpu-check.sh's PyTorch figure)"
    )
    args = parser.parse_args()

    with open(args.config, "rb") as f:
        config = tomllib.load(f)
    model_cfg, loss_cfg, opt_cfg = config["model"], config["loss"], config["optimizer"]
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    # Parameters, inputs and every tensor the loss makes land on the device.
    torch.set_default_device(args.device)
    image_side = IMAGE_SIZE // max(model_cfg["backbone"]["stem"]["input_pool"], 1)

    model = ReCoAt(model_cfg)
    print(
        f"params side={args.label} trainable={trainable(model)} "
        f"with_bn_running_stats={burn_style(model)} torch={torch.__version__} config={args.config}",
        flush=True,
    )
    if args.layers:
        layer_table(model, model_cfg)

    for size in [int(s) for s in args.batches.split(",")]:
        # Inference: eval mode (no dropout, batch norm on its running statistics) under no_grad,
        # as recoat's forward on a non-autodiff device.
        model = ReCoAt(model_cfg).eval()
        inputs, _ = batch(size, image_side)

        def forward():
            with torch.no_grad():
                model(inputs)

        measure(args.label, "forward", size, args.warmup, args.runs, args.threads, forward)

        # Prediction: what recoat's predictor runs, the eval-mode network with its batch norms
        # folded into the convolutions, under inference_mode (no autograd bookkeeping at all).
        if model.backbone is not None:
            fold_batch_norms(model.backbone)

        def predict():
            with torch.inference_mode():
                model(inputs)

        measure(args.label, "predict", size, args.warmup, args.runs, args.threads, predict)

        # Training step: train mode (dropout, batch statistics), loss, backward, Nadam with the
        # config's learning rate, betas and epsilon (Keras's 1e-7, recoat's default too) and
        # PyTorch's momentum decay 0.004, which recoat's Nadam also uses.
        model = ReCoAt(model_cfg).train()
        optimizer = torch.optim.NAdam(
            [p for p in model.parameters() if p.requires_grad],
            lr=opt_cfg["learning_rate"],
            betas=(opt_cfg.get("beta_1", 0.9), opt_cfg.get("beta_2", 0.999)),
            eps=opt_cfg.get("epsilon", 1e-7),
        )
        inputs, target = batch(size, image_side)

        def train_step():
            optimizer.zero_grad(set_to_none=True)
            trajectories, logits, _ = model(inputs)
            recoat_loss(trajectories, logits, target, loss_cfg).backward()
            optimizer.step()

        measure(
            args.label, "train_step", size, args.warmup, args.runs, args.threads, train_step
        )
        del model, optimizer


if __name__ == "__main__":
    sys.exit(main())
