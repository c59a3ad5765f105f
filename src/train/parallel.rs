//! Data-parallel training: one replica of the model per device, each on its own slice of every
//! batch, the gradients combined into one step of the one optimiser.
//!
//! The gradients are combined by one of two Burn mechanisms:
//! - `all-reduce`: Burn's distributed engine, the one burn-train's DDP strategy drives. A
//!   [`DistributedContext`] starts the gradient sync server, the replicas' parameters are marked
//!   distributed ([`Tensor::set_distributed`]), and the `backward` of each replica hands every
//!   gradient to the server, which all-reduces it across the devices as soon as all replicas have
//!   produced it, while the rest of the backward pass goes on. Burn 0.22.1 implements that
//!   collective only in its CUDA backend (NCCL): on wgpu, cubecl's `all_reduce` has no device
//!   transport and panics, and flex and ndarray refuse distributed operations. So it serves CUDA
//!   devices only.
//! - `gather`: burn-train's multi-device strategy (`MultiDeviceOptim::OptimMainDevice`): each
//!   replica runs its own autodiff graph on its own device, and its gradients
//!   ([`GradientsParams::to_device`]) are moved to the main device and summed there. Every
//!   backend, and any mix of them, can do this.
//!
//! burn-train's strategies themselves cannot be used: they drive burn-train's `Learner` (its
//! data loaders, events and checkpointer), while recoat's loop is its own (streamed epochs,
//! Nadam with the per-epoch schedule, exact resumption). The engine underneath them is plain
//! tensor API, and that is what is driven here.
//!
//! Either way the main device's replica (the first) takes the optimiser step: there is one
//! optimiser state, and the checkpoints and their resumption are exactly those of a one-device
//! run. The other replicas are forked from the updated model at the next step.
//!
//! One step over K devices equals one step over the whole batch on one device: the loss is a
//! mean over the samples with a valid future, so each replica's loss is weighted by its share of
//! those samples. Two things differ by nature, as in any data-parallel training: batch norm
//! normalises over each replica's slice (its running statistics, which Burn keeps per thread,
//! come out as the average of the replicas'), and dropout draws different masks. Replicas run
//! their forward passes in rank order, each after seeding its device's RNG from the step's seed
//! and its rank, so a run is reproducible and resumable all the same (Burn's RNGs are per
//! backend, not per device).

use crate::config::GradientSync;
use crate::data::{Batch, Example, make_batch, split_batch};
use crate::model::{
    DeviceError, DeviceKind, DeviceList, LossConfig, ReCoAt, autodiff_device, nccl_available,
    recoat_loss,
};
use burn::module::{Module, ModuleMapper, Param};
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::tensor::distributed::{DistributedConfig, DistributedContext, ReduceOperation};
use burn::tensor::{Device, Tensor};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

#[derive(Debug, thiserror::Error)]
pub enum ParallelError {
    #[error(transparent)]
    Device(#[from] DeviceError),
    #[error("gradient sync all-reduce: {0}")]
    AllReduceUnavailable(String),
    #[error("the replica on {device} failed: {message}")]
    ReplicaFailed { device: String, message: String },
    #[error(
        "a batch of {examples} examples cannot feed {devices} devices with all-reduce (each needs at least one)"
    )]
    BatchTooSmall { examples: usize, devices: usize },
}

/// The loss of a step, as on one device over the whole batch.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepLoss {
    pub total: f32,
    pub trajectory: f32,
    pub score: f32,
}

/// What one step computed: the main replica (the model with its batch-norm statistics updated)
/// and the gradients of the whole batch on the main device, for the optimiser step.
pub struct ReplicaStep {
    pub model: ReCoAt,
    pub grads: GradientsParams,
    pub loss: StepLoss,
}

/// The training devices of a run and how their gradients meet.
///
/// The replicas beyond the first run on threads of their own that live as long as this value:
/// Burn's batch norm keeps its running statistics per thread and averages them at the next
/// update, so the threads must stay the same from step to step (new threads every step would
/// pile up statistics that are never averaged).
pub struct Replicas {
    /// Autodiff devices, the main one first.
    devices: Vec<Device>,
    /// Names for messages.
    names: Vec<String>,
    /// The threads of replicas 1.., in rank order.
    workers: Vec<ReplicaThread>,
    /// Held for the run when the gradients are all-reduced: the sync server lives as long.
    collective: Option<DistributedContext>,
}

impl Replicas {
    /// The devices of `list`, with `sync` resolved against them.
    pub fn open(list: &DeviceList, sync: GradientSync) -> Result<Self, ParallelError> {
        let devices = list
            .specs()
            .iter()
            .map(|&spec| autodiff_device(spec))
            .collect::<Result<Vec<_>, _>>()?;
        let all_reduce = match (sync, all_reduce_unavailable(list)) {
            _ if list.len() == 1 => false,
            (GradientSync::Gather, _) => false,
            (GradientSync::Auto, reason) => reason.is_none(),
            (GradientSync::AllReduce, None) => true,
            (GradientSync::AllReduce, Some(reason)) => {
                return Err(ParallelError::AllReduceUnavailable(reason));
            }
        };
        let names = list.specs().iter().map(|s| s.to_string()).collect();
        Ok(Self::with_names(devices, names, all_reduce))
    }

    /// Replicas on `devices` (autodiff devices, the main one first), gradients gathered or, for
    /// distinct CUDA devices, all-reduced.
    pub fn new(devices: Vec<Device>, all_reduce: bool) -> Self {
        let names = devices.iter().map(|d| format!("{d:?}")).collect();
        Self::with_names(devices, names, all_reduce)
    }

    fn with_names(devices: Vec<Device>, names: Vec<String>, all_reduce: bool) -> Self {
        let collective = (all_reduce && devices.len() > 1).then(|| {
            DistributedContext::init(
                devices.clone(),
                DistributedConfig {
                    all_reduce_op: ReduceOperation::Mean,
                },
            )
        });
        let workers = (1..devices.len()).map(|_| ReplicaThread::spawn()).collect();
        Self {
            devices,
            names,
            workers,
            collective,
        }
    }

    /// The autodiff device that holds the model and the optimiser state.
    pub fn main_device(&self) -> &Device {
        &self.devices[0]
    }

    /// One line for the start of a run.
    pub fn describe(&self) -> String {
        match self.devices.len() {
            1 => format!("on {}", self.names[0]),
            n => format!(
                "on {n} devices ({}), gradients {}",
                self.names.join(", "),
                if self.collective.is_some() {
                    "all-reduced by Burn's distributed engine"
                } else {
                    "gathered on the first"
                }
            ),
        }
    }

    /// Forward and backward passes of `model` over `examples`, split across the devices; the
    /// caller steps the optimiser with the result. `seed` seeds dropout.
    pub fn step(
        &self,
        model: ReCoAt,
        examples: &[&Example],
        loss: &LossConfig,
        seed: u64,
    ) -> Result<ReplicaStep, ParallelError> {
        let main_device = &self.devices[0];
        if self.devices.len() == 1 {
            let batch = make_batch(examples, main_device);
            let pass = replica_pass(model, batch, main_device, loss, 1.0, seed, None);
            return Ok(ReplicaStep {
                model: pass.model,
                grads: pass.grads,
                loss: pass.loss,
            });
        }
        let slices = split_batch(examples, self.devices.len());
        let all_reduce = self.collective.is_some();
        if all_reduce && slices.iter().any(|s| s.is_empty()) {
            return Err(ParallelError::BatchTooSmall {
                examples: examples.len(),
                devices: self.devices.len(),
            });
        }
        let weights = loss_weights(&slices);
        // Replicas with nothing to do (a batch smaller than the device count) sit the step out;
        // the main one always has examples, since the first slices are the longer ones.
        let ranks: Vec<usize> = (0..slices.len())
            .filter(|&r| !slices[r].is_empty())
            .collect();
        // All-reduce averages over the replicas: scale each loss so that the mean is the sum of
        // the weighted gradients.
        let scale = if all_reduce { ranks.len() as f32 } else { 1.0 };
        let turns = Arc::new(Turnstile::default());
        let job = |turn: usize, rank: usize| ReplicaJob {
            model: model.clone(),
            batch: make_batch(slices[rank], &self.devices[rank]),
            device: self.devices[rank].clone(),
            // The main replica of a gathering step is the model itself (its gradients are already
            // where the optimiser is); the others are forked from it onto their devices.
            fork: all_reduce || rank > 0,
            mark_distributed: all_reduce,
            gather_to: (!all_reduce && rank > 0).then(|| main_device.clone()),
            loss: loss.clone(),
            scale: weights[rank] * scale,
            weight: weights[rank],
            seed: replica_seed(seed, rank),
            turn,
            turns: turns.clone(),
        };
        // Every job is made before any runs, so that each one that starts has its turn.
        let mut jobs: Vec<ReplicaJob> = ranks
            .iter()
            .enumerate()
            .map(|(turn, &rank)| job(turn, rank))
            .collect();
        let main_job = jobs.remove(0);
        for (job, &rank) in jobs.into_iter().zip(&ranks[1..]) {
            self.workers[rank - 1].send(job);
        }
        let main = catch(|| main_job.run());
        let mut passes = vec![main.map_err(|message| self.failure(0, message))];
        for &rank in &ranks[1..] {
            passes.push(
                self.workers[rank - 1]
                    .receive()
                    .map_err(|message| self.failure(rank, message)),
            );
        }
        let passes = passes.into_iter().collect::<Result<Vec<_>, _>>()?;
        Ok(combine(passes, all_reduce))
    }

    fn failure(&self, rank: usize, message: String) -> ParallelError {
        ParallelError::ReplicaFailed {
            device: self.names[rank].clone(),
            message,
        }
    }
}

/// The step of the replicas' `passes` (the main one first): their losses summed, and the
/// all-reduced gradients or the sum of the gathered ones.
fn combine(passes: Vec<ReplicaPass>, all_reduce: bool) -> ReplicaStep {
    let mut passes = passes.into_iter();
    let main = passes.next().expect("the main replica always runs");
    let mut loss = main.loss;
    let grads = if all_reduce {
        // Every replica holds the reduced gradients; the main one's are on the main device.
        for pass in passes {
            loss = loss.plus(pass.loss);
        }
        main.grads
    } else {
        let mut sum = GradientsAccumulator::new();
        sum.accumulate(&main.model, main.grads);
        for pass in passes {
            loss = loss.plus(pass.loss);
            sum.accumulate(&main.model, pass.grads);
        }
        sum.grads()
    };
    ReplicaStep {
        model: main.model,
        grads,
        loss,
    }
}

/// What one replica does in a step.
struct ReplicaJob {
    model: ReCoAt,
    batch: Batch,
    device: Device,
    fork: bool,
    mark_distributed: bool,
    /// Where to move the gradients (gathering, replicas beyond the first).
    gather_to: Option<Device>,
    loss: LossConfig,
    scale: f32,
    /// The replica's share of the batch's loss.
    weight: f32,
    seed: u64,
    turn: usize,
    turns: Arc<Turnstile>,
}

impl ReplicaJob {
    fn run(self) -> ReplicaPass {
        // The turn is taken first: a replica that fails still hands it on (the guard drops).
        let turn = self.turns.wait(self.turn);
        let mut model = if self.fork {
            self.model.fork(&self.device)
        } else {
            self.model
        };
        if self.mark_distributed {
            model = model.map(&mut MarkDistributed);
        }
        let mut pass = replica_pass(
            model,
            self.batch,
            &self.device,
            &self.loss,
            self.scale,
            self.seed,
            Some(turn),
        );
        if let Some(main) = &self.gather_to {
            pass.grads = pass.grads.to_device(main, &pass.model);
        }
        pass.loss = pass.loss.weighted(self.weight);
        pass
    }
}

/// A thread that runs one replica's jobs, step after step.
struct ReplicaThread {
    jobs: Option<Sender<ReplicaJob>>,
    results: Receiver<Result<ReplicaPass, String>>,
    handle: Option<JoinHandle<()>>,
}

impl ReplicaThread {
    fn spawn() -> Self {
        let (jobs, job_receiver) = channel::<ReplicaJob>();
        let (result_sender, results) = channel();
        let handle = std::thread::spawn(move || {
            for job in job_receiver {
                if result_sender.send(catch(|| job.run())).is_err() {
                    return;
                }
            }
        });
        Self {
            jobs: Some(jobs),
            results,
            handle: Some(handle),
        }
    }

    fn send(&self, job: ReplicaJob) {
        // A thread that has gone away shows in `receive`.
        let _ = self.jobs.as_ref().map(|jobs| jobs.send(job));
    }

    fn receive(&self) -> Result<ReplicaPass, String> {
        self.results
            .recv()
            .unwrap_or_else(|_| Err("the replica thread has stopped".into()))
    }
}

impl Drop for ReplicaThread {
    fn drop(&mut self) {
        // Closing the job channel ends the thread's loop.
        drop(self.jobs.take());
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

/// Runs `f`, turning a panic into its message.
fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(panic_message)
}

/// Why Burn's all-reduce cannot serve `list`, if it cannot.
fn all_reduce_unavailable(list: &DeviceList) -> Option<String> {
    let specs = list.specs();
    if specs.iter().any(|s| s.kind != DeviceKind::Cuda) {
        return Some(format!(
            "Burn 0.22 implements collectives only on CUDA, and {list} is not all CUDA devices; use gather"
        ));
    }
    let mut indices: Vec<usize> = specs.iter().map(|s| s.index.unwrap_or(0)).collect();
    indices.sort_unstable();
    if indices.windows(2).any(|w| w[0] == w[1]) {
        return Some(format!(
            "{list} names a device twice, and NCCL takes one replica per GPU; use gather"
        ));
    }
    if !nccl_available() {
        return Some("NCCL (libnccl) is not installed; use gather".into());
    }
    None
}

/// Each replica's share of the batch's loss: its samples with a valid future over the batch's
/// (the loss is a mean over those), or its share of the samples where none has one.
fn loss_weights(slices: &[&[&Example]]) -> Vec<f32> {
    let valid: Vec<usize> = slices
        .iter()
        .map(|s| {
            s.iter()
                .filter(|e| e.sample.future_mask.iter().any(|&v| v))
                .count()
        })
        .collect();
    let counts: Vec<usize> = match valid.iter().sum::<usize>() {
        0 => slices.iter().map(|s| s.len()).collect(),
        _ => valid,
    };
    let total = counts.iter().sum::<usize>().max(1) as f32;
    counts.iter().map(|&c| c as f32 / total).collect()
}

/// The dropout seed of replica `rank`; the main replica's is the step's, so that one device
/// draws exactly what it did before there were replicas.
fn replica_seed(seed: u64, rank: usize) -> u64 {
    seed.wrapping_add((rank as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

struct ReplicaPass {
    model: ReCoAt,
    grads: GradientsParams,
    loss: StepLoss,
}

/// Seeds, runs the forward pass (then lets the next replica have its turn) and the backward
/// pass of `loss * scale`; the reported loss is unscaled.
fn replica_pass(
    model: ReCoAt,
    batch: Batch,
    device: &Device,
    loss: &LossConfig,
    scale: f32,
    seed: u64,
    turn: Option<TurnGuard<'_>>,
) -> ReplicaPass {
    device.seed(seed);
    let output = model.forward(batch.input);
    let parts = recoat_loss(&output, &batch.target, loss);
    drop(turn);
    let objective = if scale == 1.0 {
        parts.total.clone()
    } else {
        parts.total.clone().mul_scalar(scale)
    };
    let grads = GradientsParams::from_grads(objective.backward(), &model);
    let loss = StepLoss {
        total: parts.total.into_scalar(),
        trajectory: parts.trajectory.into_scalar(),
        score: parts.score.into_scalar(),
    };
    ReplicaPass { model, grads, loss }
}

impl StepLoss {
    fn weighted(self, weight: f32) -> Self {
        Self {
            total: self.total * weight,
            trajectory: self.trajectory * weight,
            score: self.score * weight,
        }
    }

    fn plus(self, other: Self) -> Self {
        Self {
            total: self.total + other.total,
            trajectory: self.trajectory + other.trajectory,
            score: self.score + other.score,
        }
    }
}

/// Marks every parameter for Burn's gradient all-reduce (what burn-train's `ModuleSharder` does).
struct MarkDistributed;

impl ModuleMapper for MarkDistributed {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        Param::from_mapped_value(id, tensor.set_distributed(id), mapper)
    }
}

/// Lets the replicas run their forward passes one after the other, in rank order, so that the
/// dropout RNG (shared by all devices of a backend) is drawn in the same order every run.
#[derive(Default)]
struct Turnstile {
    next: Mutex<usize>,
    moved: Condvar,
}

/// The turn of one replica; the next one's starts when it is dropped (also on a panic).
struct TurnGuard<'a> {
    turns: &'a Turnstile,
    turn: usize,
}

impl Turnstile {
    fn wait(&self, turn: usize) -> TurnGuard<'_> {
        let mut next = self.next.lock().unwrap_or_else(|e| e.into_inner());
        while *next != turn {
            next = self.moved.wait(next).unwrap_or_else(|e| e.into_inner());
        }
        TurnGuard { turns: self, turn }
    }
}

impl Drop for TurnGuard<'_> {
    fn drop(&mut self) {
        *self.turns.next.lock().unwrap_or_else(|e| e.into_inner()) = self.turn + 1;
        self.turns.moved.notify_all();
    }
}

fn panic_message(payload: Box<dyn std::any::Any + Send>) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panicked".into())
}
