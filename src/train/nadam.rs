//! Nadam, Adam with Nesterov momentum (Dozat, "Incorporating Nesterov Momentum into Adam", ICLR
//! 2016 workshop), as a Burn optimiser: [`NadamConfig::init`] gives a [`ModuleOptimizer`] used like
//! Adam's, `model = optim.step(lr, model, grads)`.
//!
//! The update rule is PyTorch's `torch.optim.NAdam` (its documented algorithm and
//! `_single_tensor_nadam` in `torch/optim/nadam.py`), applied to each parameter at step
//! t = 1, 2, … with learning rate γ:
//!
//! ```text
//! g_t = ∇f(θ_{t-1}) + λ θ_{t-1}                      (λ: optional weight decay)
//! μ_t = β1 (1 - ½ 0.96^(t ψ)),  μ_{t+1} = β1 (1 - ½ 0.96^((t+1) ψ))
//! Π_t = μ_1 μ_2 … μ_t
//! m_t = β1 m_{t-1} + (1 - β1) g_t
//! v_t = β2 v_{t-1} + (1 - β2) g_t²,   v̂_t = v_t / (1 - β2^t)
//! θ_t = θ_{t-1} - γ [(1 - μ_t)/(1 - Π_t) g_t + μ_{t+1}/(1 - Π_t μ_{t+1}) m_t] / (√v̂_t + ε)
//! ```
//!
//! ψ is the momentum decay (0.004). ε defaults to 1e-7, Keras/TensorFlow's default, since the
//! ReCoAt paper trained with TensorFlow (PyTorch's default is 1e-8). Gradient clipping, when
//! configured, is applied to each parameter's gradient before the update.
//!
//! On flex the update is one parallel pass over θ, g, m and v in place ([`Nadam::flex_update`]):
//! the same f32 operations in the same order as the sixteen tensor operations it replaces
//! ([`Nadam::tensor_update`], which every other backend runs), each of which was a pass of its
//! own on one thread, together 5 % of the paper's training step at batch 8.
//!
//! The per-parameter state (t, Π_t, m_t, v_t) is part of the optimiser record
//! ([`ModuleOptimizer::to_record`], [`ModuleOptimizer::save`]), so a resumed run continues exactly.

use burn::config::Config;
use burn::grad_clipping::GradientClippingConfig;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{LearningRate, ModuleOptimizer, Optimizer, RecordState, StateSink, StateSource};
use burn::store::burn_pack::Scalar;
use burn::tensor::{DType, Device, Tensor, TensorData};
use multiversion::multiversion;
use rayon::prelude::*;

use crate::model::on_flex;

/// Configuration of [`Nadam`]; hyper-parameters are `f64`, like PyTorch's (Burn's Adam uses `f32`).
#[derive(Config, Debug)]
pub struct NadamConfig {
    /// Decay rate of the first moment, β1.
    #[config(default = 0.9)]
    pub beta_1: f64,
    /// Decay rate of the second moment, β2.
    #[config(default = 0.999)]
    pub beta_2: f64,
    /// ε, added to √v̂ for numerical stability: Keras/TensorFlow's default, not PyTorch's 1e-8.
    #[config(default = 1e-7)]
    pub epsilon: f64,
    /// ψ, how fast the momentum coefficient μ_t rises towards β1 (PyTorch's `momentum_decay`).
    #[config(default = 0.004)]
    pub momentum_decay: f64,
    /// L2 penalty λ added to the gradient (PyTorch's `weight_decay`, not decoupled as in AdamW).
    pub weight_decay: Option<WeightDecayConfig>,
    /// Clipping of each parameter's gradient before the update.
    pub grad_clipping: Option<GradientClippingConfig>,
}

impl NadamConfig {
    /// The per-parameter optimiser, e.g. for [`ModuleOptimizer::with_group`]; it ignores
    /// `grad_clipping`, which only [`init`](Self::init) applies.
    pub fn build(&self) -> Nadam {
        Nadam {
            beta_1: self.beta_1,
            beta_2: self.beta_2,
            epsilon: self.epsilon,
            momentum_decay: self.momentum_decay,
            penalty: self.weight_decay.as_ref().map(|decay| decay.penalty),
        }
    }

    /// The optimiser of a whole module, with the configured gradient clipping.
    pub fn init(&self) -> ModuleOptimizer {
        let optimizer = ModuleOptimizer::from(self.build());
        match &self.grad_clipping {
            Some(clipping) => optimizer.with_grad_clipping(clipping.init()),
            None => optimizer,
        }
    }
}

/// The Nadam update of one parameter tensor (see the module documentation).
#[derive(Clone)]
pub struct Nadam {
    beta_1: f64,
    beta_2: f64,
    epsilon: f64,
    momentum_decay: f64,
    /// λ, the L2 penalty, if any.
    penalty: Option<f32>,
}

/// The scalars of one parameter's update at step t.
struct Update {
    step: usize,
    mu_product: f64,
    /// 1 - β2^t, which divides v_t into v̂_t.
    second_moment_correction: f64,
    /// γ (1 - μ_t) / (1 - Π_t)
    gradient_weight: f64,
    /// γ μ_{t+1} / (1 - Π_t μ_{t+1})
    momentum_weight: f64,
}

/// Values per rayon task of the fused update at least.
const VALUES_PER_TASK: usize = 1 << 15;

impl Nadam {
    /// μ_t, the momentum coefficient of step `step`.
    fn momentum_coefficient(&self, step: usize) -> f64 {
        self.beta_1 * (1.0 - 0.5 * 0.96_f64.powf(step as f64 * self.momentum_decay))
    }

    /// The scalars of update t = `step` + 1, after `step` updates whose momentum coefficients
    /// multiply to `mu_product` (0 and 1 for a fresh state).
    fn update(&self, lr: LearningRate, step: usize, mu_product: f64) -> Update {
        let step = step + 1;
        let mu = self.momentum_coefficient(step);
        let mu_next = self.momentum_coefficient(step + 1);
        let mu_product = mu_product * mu;
        Update {
            step,
            mu_product,
            second_moment_correction: 1.0 - self.beta_2.powf(step as f64),
            gradient_weight: lr * (1.0 - mu) / (1.0 - mu_product),
            momentum_weight: lr * mu_next / (1.0 - mu_product * mu_next),
        }
    }

    /// θ_t, m_t and v_t through Burn's tensor operations.
    fn tensor_update<const D: usize>(
        &self,
        update: &Update,
        tensor: Tensor<D>,
        mut grad: Tensor<D>,
        [first_moment, second_moment]: [Tensor<D>; 2],
    ) -> [Tensor<D>; 3] {
        // Burn's `WeightDecay::transform`, whose λ it keeps private.
        if let Some(penalty) = self.penalty {
            grad = tensor.clone().mul_scalar(penalty).add(grad);
        }
        let first_moment = first_moment
            .mul_scalar(self.beta_1)
            .add(grad.clone().mul_scalar(1.0 - self.beta_1));
        let second_moment = second_moment
            .mul_scalar(self.beta_2)
            .add(grad.clone().square().mul_scalar(1.0 - self.beta_2));
        let denominator = second_moment
            .clone()
            .div_scalar(update.second_moment_correction)
            .sqrt()
            .add_scalar(self.epsilon);
        let step = grad
            .mul_scalar(update.gradient_weight)
            .add(first_moment.clone().mul_scalar(update.momentum_weight))
            .div(denominator);
        [tensor - step, first_moment, second_moment]
    }

    /// [`Nadam::tensor_update`] of f32 tensors `[θ, g, m, v]` as one pass over the values, in
    /// place where the tensors hold their buffers alone (flex's `into_data` copies only a shared
    /// one).
    fn flex_update<const D: usize>(
        &self,
        update: &Update,
        [tensor, grad, first_moment, second_moment]: [Tensor<D>; 4],
    ) -> [Tensor<D>; 3] {
        let (device, shape) = (tensor.device(), tensor.shape());
        let values = |tensor: Tensor<D>| {
            (tensor.into_data().try_into_vec::<f32>()).expect("an f32 tensor's values")
        };
        let (mut theta, grad) = (values(tensor), values(grad));
        let (mut m, mut v) = (values(first_moment), values(second_moment));
        let coefficients = Coefficients {
            beta_1: self.beta_1 as f32,
            beta_2: self.beta_2 as f32,
            one_minus_beta_1: (1.0 - self.beta_1) as f32,
            one_minus_beta_2: (1.0 - self.beta_2) as f32,
            epsilon: self.epsilon as f32,
            correction: update.second_moment_correction as f32,
            gradient_weight: update.gradient_weight as f32,
            momentum_weight: update.momentum_weight as f32,
            penalty: self.penalty,
        };
        theta
            .par_chunks_mut(VALUES_PER_TASK)
            .zip(grad.par_chunks(VALUES_PER_TASK))
            .zip(m.par_chunks_mut(VALUES_PER_TASK))
            .zip(v.par_chunks_mut(VALUES_PER_TASK))
            .for_each(|(((theta, grad), m), v)| nadam_pass(&coefficients, theta, grad, m, v));
        let tensor =
            |values: Vec<f32>| Tensor::from_data(TensorData::new(values, shape.clone()), &device);
        [tensor(theta), tensor(m), tensor(v)]
    }
}

/// The f32 constants of one update in [`Nadam::flex_update`].
struct Coefficients {
    beta_1: f32,
    beta_2: f32,
    one_minus_beta_1: f32,
    one_minus_beta_2: f32,
    epsilon: f32,
    correction: f32,
    gradient_weight: f32,
    momentum_weight: f32,
    /// λ, where weight decay is on.
    penalty: Option<f32>,
}

/// One task's values of [`Nadam::flex_update`], in place. The penalty's branch is taken once,
/// outside the loop, so that the loop is vectorised (with AVX2 where the CPU has it: eight
/// square roots and divisions at a time instead of one); Rust fuses no multiply-add on its own,
/// so every target computes the same f32 values.
#[multiversion(targets("x86_64+avx2+fma"))]
fn nadam_pass(c: &Coefficients, theta: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
    #[inline(always)]
    fn run(
        c: &Coefficients,
        penalised: impl Fn(f32, f32) -> f32,
        theta: &mut [f32],
        grad: &[f32],
        m: &mut [f32],
        v: &mut [f32],
    ) {
        for (((theta, &grad), m), v) in theta.iter_mut().zip(grad).zip(m).zip(v) {
            let grad = penalised(*theta, grad);
            *m = *m * c.beta_1 + grad * c.one_minus_beta_1;
            *v = *v * c.beta_2 + grad * grad * c.one_minus_beta_2;
            let denominator = (*v / c.correction).sqrt() + c.epsilon;
            *theta -= (grad * c.gradient_weight + *m * c.momentum_weight) / denominator;
        }
    }
    match c.penalty {
        Some(penalty) => run(c, |theta, grad| theta * penalty + grad, theta, grad, m, v),
        None => run(c, |_, grad| grad, theta, grad, m, v),
    }
}

/// Nadam's state for one parameter, after `step` updates.
#[derive(Clone)]
pub struct NadamState<const D: usize> {
    /// Number of updates taken, t.
    pub step: usize,
    /// Π_t, the product of the momentum coefficients μ_1 … μ_t.
    pub mu_product: f64,
    /// m_t, the running mean of the gradient.
    pub first_moment: Tensor<D>,
    /// v_t, the running mean of the squared gradient.
    pub second_moment: Tensor<D>,
}

impl Optimizer for Nadam {
    type State<const D: usize> = NadamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let state = state.unwrap_or_else(|| NadamState {
            step: 0,
            mu_product: 1.0,
            first_moment: grad.zeros_like(),
            second_moment: grad.zeros_like(),
        });
        let update = self.update(lr, state.step, state.mu_product);
        let tensors = [tensor, grad, state.first_moment, state.second_moment];
        let f32_values = tensors.iter().all(|tensor| tensor.dtype() == DType::F32);
        let [tensor, first_moment, second_moment] = match on_flex(&tensors[0].device()) {
            true if f32_values => self.flex_update(&update, tensors),
            _ => {
                let [tensor, grad, first_moment, second_moment] = tensors;
                self.tensor_update(&update, tensor, grad, [first_moment, second_moment])
            }
        };
        let state = NadamState {
            step: update.step,
            mu_product: update.mu_product,
            first_moment,
            second_moment,
        };
        (tensor, Some(state))
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        NadamState {
            first_moment: state.first_moment.to_device(device),
            second_moment: state.second_moment.to_device(device),
            ..state
        }
    }
}

// Burn's `#[derive(RecordState)]` only expands inside burn-optim, hence this hand-written
// equivalent: two scalars and two tensors per parameter.
impl<const D: usize> RecordState for NadamState<D> {
    fn state_flatten(&self, prefix: &str, out: &mut StateSink) {
        out.push_scalar(prefix, "step", Scalar::from(self.step));
        out.push_scalar(prefix, "mu_product", Scalar::from(self.mu_product));
        out.push_tensor(prefix, "first_moment", self.first_moment.to_data());
        out.push_tensor(prefix, "second_moment", self.second_moment.to_data());
    }

    fn state_unflatten(prefix: &str, src: &mut StateSource, device: &Device) -> Option<Self> {
        Some(Self {
            step: src.take_scalar(prefix, "step")?.try_into().ok()?,
            mu_product: src.take_scalar(prefix, "mu_product")?.try_into().ok()?,
            first_moment: Tensor::from_data(src.take_tensor(prefix, "first_moment")?, device),
            second_moment: Tensor::from_data(src.take_tensor(prefix, "second_moment")?, device),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::{Module, Param};
    use burn::optim::GradientsParams;

    const LEARNING_RATE: LearningRate = 0.01;
    const INITIAL_VALUES: [f64; 3] = [0.5, -1.2, 2.0];
    const GRADIENTS: [[f64; 3]; 5] = [
        [0.1, -0.3, 0.8],
        [0.2, 0.1, -0.5],
        [-0.4, 0.25, 0.3],
        [0.05, -0.6, 0.9],
        [0.3, 0.2, -0.1],
    ];
    /// θ_5 for `INITIAL_VALUES`, `GRADIENTS`, `LEARNING_RATE` and the default config, from a
    /// plain-Python (f64) transliteration of PyTorch's `_single_tensor_nadam`
    /// (torch/optim/nadam.py) with eps = 1e-7, as PyTorch itself could not be installed quickly.
    const PYTORCH_RULE_VALUES: [f64; 3] =
        [0.480843809673108, -1.1916588640093353, 1.9823092397105386];
    /// The same with `weight_decay = 0.1`.
    const PYTORCH_RULE_VALUES_WEIGHT_DECAY: [f64; 3] =
        [0.47739787917654203, -1.1805758060806333, 1.9755439383650892];

    #[derive(Module, Debug)]
    struct Weights {
        values: Param<Tensor<1>>,
    }

    #[derive(Module, Debug)]
    struct Affine {
        weight: Param<Tensor<2>>,
        bias: Param<Tensor<1>>,
    }

    fn device() -> Device {
        Device::flex().autodiff()
    }

    fn values<const D: usize>(param: &Param<Tensor<D>>) -> Vec<f32> {
        param.val().try_into_vec_as::<f32>().unwrap()
    }

    /// θ after Nadam's updates with `gradients`, straight from the published rule in f64; each
    /// gradient element g goes through `transform_gradient(g, θ)` first (weight decay, clipping).
    fn reference_nadam(
        gradients: &[[f64; 3]],
        transform_gradient: impl Fn(f64, f64) -> f64,
    ) -> [f64; 3] {
        let (beta_1, beta_2, epsilon, momentum_decay) = (0.9_f64, 0.999_f64, 1e-7, 0.004);
        let mu = |t: f64| beta_1 * (1.0 - 0.5 * 0.96_f64.powf(t * momentum_decay));
        let mut theta = INITIAL_VALUES;
        let (mut m, mut v, mut mu_product) = ([0.0; 3], [0.0; 3], 1.0);
        for (index, gradient) in gradients.iter().enumerate() {
            let t = (index + 1) as f64;
            mu_product *= mu(t);
            for i in 0..3 {
                let g = transform_gradient(gradient[i], theta[i]);
                m[i] = beta_1 * m[i] + (1.0 - beta_1) * g;
                v[i] = beta_2 * v[i] + (1.0 - beta_2) * g * g;
                let v_hat = v[i] / (1.0 - beta_2.powf(t));
                let nesterov_step = (1.0 - mu(t)) / (1.0 - mu_product) * g
                    + mu(t + 1.0) / (1.0 - mu_product * mu(t + 1.0)) * m[i];
                theta[i] -= LEARNING_RATE * nesterov_step / (v_hat.sqrt() + epsilon);
            }
        }
        theta
    }

    /// Runs `config`'s optimiser with the loss Σ values · gradient, whose gradient is exactly
    /// `gradient`, and checks θ against `expected(steps)` after every step.
    fn assert_follows(config: NadamConfig, expected: impl Fn(&[[f64; 3]]) -> [f64; 3]) {
        let device = device();
        let mut weights = Weights {
            values: Param::from_data(INITIAL_VALUES, &device),
        };
        let mut optimizer = config.init();
        for step in 1..=GRADIENTS.len() {
            let gradient = Tensor::<1>::from_floats(GRADIENTS[step - 1], &device);
            let loss = (weights.values.val() * gradient).sum();
            let grads = GradientsParams::from_grads(loss.backward(), &weights);
            weights = optimizer.step(LEARNING_RATE, weights, grads);

            let expected = expected(&GRADIENTS[..step]);
            for (actual, expected) in values(&weights.values).iter().zip(expected) {
                assert!(
                    (*actual as f64 - expected).abs() < 1e-6,
                    "step {step}: {actual} != {expected}"
                );
            }
        }
    }

    fn assert_close(actual: [f64; 3], expected: [f64; 3], tolerance: f64) {
        for (actual, expected) in actual.iter().zip(expected) {
            assert!(
                (actual - expected).abs() < tolerance,
                "{actual} != {expected}"
            );
        }
    }

    /// The fused update on flex gives the tensor operations' θ, m and v, with and without
    /// weight decay, over several steps of a tensor that spans several rayon tasks.
    #[test]
    fn flex_update_equals_tensor_update() {
        use rand::{Rng, SeedableRng};
        let device = Device::flex();
        let shape = [3, VALUES_PER_TASK + 17];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut draw = |scale: f32| {
            let values: Vec<f32> = (0..shape.iter().product::<usize>())
                .map(|_| rng.random_range(-scale..scale))
                .collect();
            Tensor::<2>::from_data(TensorData::new(values, shape), &device)
        };
        for weight_decay in [None, Some(WeightDecayConfig::new(0.05))] {
            let nadam = NadamConfig::new().with_weight_decay(weight_decay).build();
            let zeros = || Tensor::<2>::zeros(shape, &device);
            let mut fused = [draw(2.0), zeros(), zeros()];
            let mut reference = fused.clone();
            let mut mu_product = 1.0;
            for step in 0..4 {
                let grad = draw(0.5);
                let update = nadam.update(0.01, step, mu_product);
                mu_product = update.mu_product;
                let [theta, m, v] = fused;
                fused = nadam.flex_update(&update, [theta, grad.clone(), m, v]);
                let [theta, m, v] = reference;
                reference = nadam.tensor_update(&update, theta, grad, [m, v]);
                for (name, fused, reference) in [
                    ("theta", &fused[0], &reference[0]),
                    ("m", &fused[1], &reference[1]),
                    ("v", &fused[2], &reference[2]),
                ] {
                    let scale = reference.clone().abs().max().into_scalar::<f32>();
                    let difference = (fused.clone() - reference.clone())
                        .abs()
                        .max()
                        .into_scalar::<f32>();
                    assert!(
                        difference <= 1e-6 * scale,
                        "step {step}, {name}: differs by {difference} of {scale}"
                    );
                }
            }
        }
    }

    #[test]
    fn follows_pytorch_rule() {
        assert_close(
            reference_nadam(&GRADIENTS, |g, _| g),
            PYTORCH_RULE_VALUES,
            1e-12,
        );
        assert_follows(NadamConfig::new(), |steps| reference_nadam(steps, |g, _| g));
    }

    #[test]
    fn adds_weight_decay_to_gradient() {
        let decay = 0.1;
        assert_close(
            reference_nadam(&GRADIENTS, |g, theta| g + decay * theta),
            PYTORCH_RULE_VALUES_WEIGHT_DECAY,
            1e-12,
        );
        let config =
            NadamConfig::new().with_weight_decay(Some(WeightDecayConfig::new(decay as f32)));
        assert_follows(config, |steps| {
            reference_nadam(steps, |g, theta| g + decay * theta)
        });
    }

    #[test]
    fn clips_gradient_before_update() {
        let limit = 0.2;
        let config = NadamConfig::new()
            .with_grad_clipping(Some(GradientClippingConfig::Value(limit as f32)));
        assert_follows(config, |steps| {
            reference_nadam(steps, |g, _| g.clamp(-limit, limit))
        });
    }

    #[test]
    fn minimises_quadratic() {
        let device = device();
        let target = Tensor::<1>::from_floats([1.0, -2.0, 0.5], &device);
        let loss = |weights: &Weights| (weights.values.val() - target.clone()).square().sum();
        let mut weights = Weights {
            values: Param::from_data(INITIAL_VALUES, &device),
        };
        let mut optimizer = NadamConfig::new().init();
        let initial_loss = loss(&weights).into_scalar::<f32>();
        for _ in 0..300 {
            let grads = GradientsParams::from_grads(loss(&weights).backward(), &weights);
            weights = optimizer.step(0.05, weights, grads);
        }
        let final_loss = loss(&weights).into_scalar::<f32>();
        assert!(
            final_loss < 1e-3 * initial_loss,
            "loss {initial_loss} -> {final_loss}"
        );
    }

    /// Squared error of an affine map on inputs that change with `step`.
    fn affine_gradients(model: &Affine, step: usize, device: &Device) -> GradientsParams {
        let inputs = Tensor::<2>::from_floats([[1.0, 0.5 * step as f32], [-0.5, 2.0]], device);
        let targets = Tensor::<2>::from_floats([[1.0, -1.0], [0.5, 0.25]], device);
        let outputs = inputs.matmul(model.weight.val()) + model.bias.val().unsqueeze::<2>();
        let loss = (outputs - targets).square().sum();
        GradientsParams::from_grads(loss.backward(), model)
    }

    #[test]
    fn resumes_identically_from_saved_checkpoint() {
        let device = device();
        let new_model = || Affine {
            weight: Param::from_data([[0.3, -0.2], [0.1, 0.4]], &device),
            bias: Param::from_data([0.05, -0.1], &device),
        };
        let config = NadamConfig::new().with_weight_decay(Some(WeightDecayConfig::new(0.01)));
        let train = |mut model: Affine, optimizer: &mut ModuleOptimizer, steps| {
            for step in steps {
                let grads = affine_gradients(&model, step, &device);
                model = optimizer.step(LEARNING_RATE, model, grads);
            }
            model
        };

        let mut optimizer = config.init();
        let uninterrupted = train(new_model(), &mut optimizer, 0..6);

        let directory = tempfile::tempdir().unwrap();
        let model_path = directory.path().join("model.bpk");
        let optimizer_path = directory.path().join("optimizer.bpk");
        let mut optimizer = config.init();
        let model = train(new_model(), &mut optimizer, 0..3);
        assert_eq!(optimizer.to_record().len(), 4, "two moments per parameter");
        model.save_file(&model_path).unwrap();
        optimizer.save(&optimizer_path).unwrap();
        drop(optimizer);

        // Fresh parameters get new ids; loading the model restores the saved ids, which key the
        // optimiser state.
        let mut optimizer = config.init().load(&optimizer_path).unwrap();
        let resumed = train(new_model().load_file(&model_path), &mut optimizer, 3..6);
        assert_eq!(values(&resumed.weight), values(&uninterrupted.weight));
        assert_eq!(values(&resumed.bias), values(&uninterrupted.bias));

        let without_state = train(new_model().load_file(&model_path), &mut config.init(), 3..6);
        assert_ne!(values(&without_state.weight), values(&uninterrupted.weight));
    }
}
