//! Training: AdamW on the summed cross-entropies of the primitive head and the argument
//! pointers (teacher-forced on the target primitive), in seeded shuffled mini-batches.
//!
//! Determinism: parameters are initialised from the project's counter-based [`Rng`] (not the
//! framework's generator), batches are drawn in a seeded order, and every reduction runs in a
//! fixed order on the CPU, so the same data, options and seed give the same checkpoint bytes.

use crate::LearnError;
use crate::data::{self, Sample};
use crate::features::{self, Encoded};
use crate::model::{
    self, Batch, MAX_ARGS, ModelConfig, Params, Policy, Vocab, init_values, param_shapes,
};
use candle_core::{D, Device, Tensor, Var};
use candle_nn::Optimizer;
use dynaplan_core::rng::Rng;
use serde_json::json;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Options of `dynaplan train`.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    pub data: Vec<PathBuf>,
    pub out: PathBuf,
    /// Start from this checkpoint (its sizes; its vocabulary grows with new words).
    pub init: Option<PathBuf>,
    pub seed: u64,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub weight_decay: f64,
    /// Network sizes for a fresh model (ignored with `init`).
    pub model: ModelConfig,
    /// Name written into config.json (served as the model id).
    pub name: Option<String>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            data: vec![],
            out: PathBuf::new(),
            init: None,
            seed: 0,
            epochs: 20,
            batch: 32,
            lr: 2e-3,
            weight_decay: 0.01,
            model: ModelConfig::default(),
            name: None,
        }
    }
}

/// What a training run did (also written into config.json under `training`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct TrainReport {
    pub samples: usize,
    /// Targets whose arguments are not all in the context's `object_list` (their missing
    /// arguments carry no pointer loss).
    pub args_outside_object_list: usize,
    pub epochs: usize,
    /// Mean loss of each epoch.
    pub epoch_loss: Vec<f64>,
    /// Exact-match accuracy (primitive and all arguments) on the training samples at the end.
    pub train_exact: f64,
    pub train_primitive: f64,
}

struct Target {
    prim: u32,
    /// Object-list index per argument position (None: no pointer loss there).
    args: [Option<u32>; MAX_ARGS],
}

fn err(e: candle_core::Error) -> LearnError {
    LearnError::Model(e.to_string())
}

fn targets(samples: &[Sample], enc: &[Encoded], vocab: &Vocab) -> (Vec<Target>, usize) {
    let mut outside = 0;
    let t = samples
        .iter()
        .zip(enc)
        .map(|(s, e)| {
            let prim = vocab
                .primitives
                .iter()
                .position(|p| *p == s.primitive)
                .expect("vocabulary holds every target primitive") as u32;
            let mut args = [None; MAX_ARGS];
            let mut missing = false;
            for (j, a) in s.args.iter().enumerate() {
                let k = e.objects.iter().position(|o| o == a).map(|k| k as u32);
                missing |= k.is_none();
                if j < MAX_ARGS {
                    args[j] = k;
                }
            }
            outside += missing as usize;
            Target { prim, args }
        })
        .collect();
    (t, outside)
}

/// Arity of each primitive as seen in training (most common argument count, ties to fewer).
fn seen_arity(samples: &[Sample]) -> Vec<(String, usize)> {
    let mut counts: BTreeMap<String, BTreeMap<usize, usize>> = BTreeMap::new();
    for s in samples {
        *counts
            .entry(s.primitive.clone())
            .or_default()
            .entry(s.args.len())
            .or_default() += 1;
    }
    counts
        .into_iter()
        .map(|(p, c)| {
            let a = c
                .iter()
                .max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0)))
                .map_or(0, |(a, _)| *a);
            (p, a)
        })
        .collect()
}

/// Initial variables: fresh (seeded), or from a checkpoint with its tables grown to `vocab`.
fn init_vars(
    cfg: &ModelConfig,
    vocab: &Vocab,
    init: Option<&Policy>,
    seed: u64,
) -> Result<BTreeMap<String, Var>, LearnError> {
    let mut vars = BTreeMap::new();
    for (i, (name, shape)) in param_shapes(cfg, vocab).into_iter().enumerate() {
        let mut rng = Rng::new(seed, i as u64, 0x1417);
        let fresh = init_values(&name, &shape, &mut rng);
        let values = match init.and_then(|p| p.params.get(&name)) {
            Some(old) => {
                let old_v: Vec<f32> = old.flatten_all().and_then(|t| t.to_vec1()).map_err(err)?;
                let od = old.dims();
                if od == shape.as_slice() {
                    old_v
                } else if name == "head.prim.w" {
                    // [d, P_old] -> [d, P]: old columns kept, new ones fresh.
                    let (d, po, p) = (shape[0], od[1], shape[1]);
                    let mut v = fresh.clone();
                    for r in 0..d {
                        v[r * p..r * p + po].copy_from_slice(&old_v[r * po..(r + 1) * po]);
                    }
                    v
                } else if od.len() == shape.len() && od[1..] == shape[1..] && od[0] <= shape[0] {
                    // Row tables (words, primitives): old rows kept, new rows fresh.
                    let mut v = fresh.clone();
                    v[..old_v.len()].copy_from_slice(&old_v);
                    v
                } else {
                    return Err(LearnError::Input(format!(
                        "--init: tensor `{name}` has shape {od:?}, cannot grow it to {shape:?}"
                    )));
                }
            }
            None => fresh,
        };
        let t = Tensor::from_vec(values, shape.as_slice(), &Device::Cpu).map_err(err)?;
        vars.insert(name, Var::from_tensor(&t).map_err(err)?);
    }
    Ok(vars)
}

fn loss_of(
    p: &Params,
    cfg: &ModelConfig,
    batch: &Batch,
    tg: &[&Target],
) -> candle_core::Result<Tensor> {
    let dev = &Device::Cpu;
    let e = model::encode(p, cfg, batch)?;
    let prims: Vec<u32> = tg.iter().map(|t| t.prim).collect();
    let prims = Tensor::new(prims.as_slice(), dev)?;
    let logits = model::prim_logits(p, &e)?;
    let mut loss = candle_nn::loss::cross_entropy(&logits, &prims)?;
    for j in 0..MAX_ARGS {
        let w: Vec<f32> = tg
            .iter()
            .map(|t| t.args[j].is_some() as u8 as f32)
            .collect();
        let n: f32 = w.iter().sum();
        if n == 0.0 {
            continue;
        }
        let idx: Vec<u32> = tg.iter().map(|t| t.args[j].unwrap_or(0)).collect();
        let idx = Tensor::new(idx.as_slice(), dev)?.unsqueeze(1)?;
        let w = Tensor::new(w.as_slice(), dev)?;
        let s = model::arg_scores(p, cfg, &e, batch, j, &prims)?;
        let lp = candle_nn::ops::log_softmax(&s, D::Minus1)?;
        let picked = lp.gather(&idx, 1)?.squeeze(1)?;
        let l = ((picked * w)?.sum_all()? * (-1.0 / n as f64))?;
        loss = (loss + l)?;
    }
    Ok(loss)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    std::fs::write(path, bytes).map_err(|e| LearnError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Save a checkpoint folder.
pub fn save(dir: &Path, policy: &Policy, training: serde_json::Value) -> Result<(), LearnError> {
    std::fs::create_dir_all(dir).map_err(|e| LearnError::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let tensors: HashMap<String, Tensor> = policy
        .params
        .iter()
        .map(|(k, v)| (k.clone(), v.detach()))
        .collect();
    let path = dir.join("model.safetensors");
    candle_core::safetensors::save(&tensors, &path)
        .map_err(|e| LearnError::Model(format!("{}: {e}", path.display())))?;
    let config = json!({
        "format": "dynaplan-policy/1",
        "name": policy.name,
        "model": policy.cfg,
        "features": {
            "num_flags": features::NUM_FLAGS,
            "max_words": features::MAX_WORDS,
            "max_relations": features::MAX_RELATIONS,
            "max_history": features::MAX_HISTORY,
            "max_slots": model::MAX_SLOTS,
            "max_args": MAX_ARGS,
        },
        "training": training,
    });
    write(
        &dir.join("config.json"),
        (serde_json::to_string_pretty(&config).expect("json") + "\n").as_bytes(),
    )?;
    write(
        &dir.join("vocab.json"),
        (serde_json::to_string_pretty(&policy.vocab).expect("json") + "\n").as_bytes(),
    )
}

/// Exact-match and primitive accuracy of a policy on samples.
pub fn accuracy(policy: &Policy, samples: &[Sample]) -> Result<(f64, f64), LearnError> {
    let (mut exact, mut prim) = (0usize, 0usize);
    for s in samples {
        let d = policy.decide(&s.context)?;
        prim += (d.primitive == s.primitive) as usize;
        exact += (d.primitive == s.primitive && d.args == s.args) as usize;
    }
    let n = samples.len().max(1) as f64;
    Ok((exact as f64 / n, prim as f64 / n))
}

/// Refuse options that cannot train: no batch, a learning rate or weight decay that is not a
/// finite number (a NaN rate would write an all-NaN model). `epochs: 0` writes the initial
/// weights (the experiment's untrained reference); the CLI refuses `--epochs 0`.
fn check_options(opts: &TrainOptions) -> Result<(), LearnError> {
    if opts.batch == 0 {
        return Err(LearnError::Input("--batch must be at least 1".into()));
    }
    if !(opts.lr.is_finite() && opts.lr > 0.0) {
        return Err(LearnError::Input(format!(
            "--lr must be a finite number above 0, got {}",
            opts.lr
        )));
    }
    if !(opts.weight_decay.is_finite() && opts.weight_decay >= 0.0) {
        return Err(LearnError::Input(format!(
            "--weight-decay must be a finite number of at least 0, got {}",
            opts.weight_decay
        )));
    }
    Ok(())
}

/// The ids of the samples of a batch, for an error message (at most 4, then a count).
fn sample_ids(samples: &[Sample], chunk: &[usize]) -> String {
    let ids: Vec<&str> = chunk
        .iter()
        .take(4)
        .map(|&i| samples[i].origin.as_str())
        .collect();
    match chunk.len() {
        n if n > 4 => format!("{} and {} more", ids.join(", "), n - 4),
        _ => ids.join(", "),
    }
}

/// Train and write the checkpoint; `log` is told each epoch's mean loss.
pub fn train(
    opts: &TrainOptions,
    mut log: impl FnMut(usize, f64),
) -> Result<TrainReport, LearnError> {
    check_options(opts)?;
    let samples = data::read_dirs(&opts.data)?;
    if samples.is_empty() {
        return Err(LearnError::Input(format!(
            "no SFT samples in {}",
            opts.data
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let init = opts.init.as_deref().map(Policy::load).transpose()?;
    let enc: Vec<Encoded> = samples
        .iter()
        .map(|s| features::encode(&s.context))
        .collect();
    let (cfg, mut vocab) = match &init {
        Some(p) => (p.cfg.clone(), p.vocab.clone()),
        None => (opts.model.clone(), Vocab::base()),
    };
    if cfg.heads == 0 || cfg.d_model % cfg.heads != 0 {
        return Err(LearnError::Input(format!(
            "d_model {} is not a multiple of heads {}",
            cfg.d_model, cfg.heads
        )));
    }
    vocab.extend(
        enc.iter()
            .flat_map(|e| e.tokens.iter().flat_map(|t| t.words.iter().cloned())),
        &seen_arity(&samples),
    );
    let (tg, outside) = targets(&samples, &enc, &vocab);
    let vars = init_vars(&cfg, &vocab, init.as_ref(), opts.seed)?;
    let params: Params = vars
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
        .collect();
    let index: HashMap<String, u32> = vocab
        .words
        .iter()
        .enumerate()
        .map(|(i, w)| (w.clone(), i as u32))
        .collect();
    let mut opt = candle_nn::AdamW::new(
        vars.values().cloned().collect(),
        candle_nn::ParamsAdamW {
            lr: opts.lr,
            weight_decay: opts.weight_decay,
            ..Default::default()
        },
    )
    .map_err(err)?;
    let mut order: Vec<usize> = (0..samples.len()).collect();
    let mut epoch_loss = vec![];
    for epoch in 0..opts.epochs {
        let mut rng = Rng::new(opts.seed, epoch as u64, 0x5eed);
        for i in (1..order.len()).rev() {
            let j = rng.below(i + 1);
            order.swap(i, j);
        }
        let (mut sum, mut batches) = (0.0, 0usize);
        for chunk in order.chunks(opts.batch) {
            let items: Vec<&Encoded> = chunk.iter().map(|&i| &enc[i]).collect();
            let t: Vec<&Target> = chunk.iter().map(|&i| &tg[i]).collect();
            let batch = Batch::new(&items, &index)?;
            let loss = loss_of(&params, &cfg, &batch, &t).map_err(err)?;
            let value = loss.to_scalar::<f32>().map_err(err)? as f64;
            if !value.is_finite() {
                return Err(LearnError::Model(format!(
                    "the loss became {value} in epoch {} at batch {} (samples {}); nothing was \
                     written: lower --lr or check the data",
                    epoch + 1,
                    batches + 1,
                    sample_ids(&samples, chunk)
                )));
            }
            sum += value;
            batches += 1;
            opt.backward_step(&loss).map_err(err)?;
        }
        let mean = sum / batches.max(1) as f64;
        log(epoch, mean);
        epoch_loss.push((mean * 1e6).round() / 1e6);
    }
    let name = opts.name.clone().unwrap_or_else(|| {
        opts.out
            .file_name()
            .map_or("dynaplanner".into(), |n| n.to_string_lossy().into_owned())
    });
    let plain: Params = vars
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().detach()))
        .collect();
    let policy = Policy::from_parts(cfg, vocab, plain, name);
    let (exact, prim) = accuracy(&policy, &samples)?;
    let report = TrainReport {
        samples: samples.len(),
        args_outside_object_list: outside,
        epochs: opts.epochs,
        epoch_loss,
        train_exact: (exact * 1e4).round() / 1e4,
        train_primitive: (prim * 1e4).round() / 1e4,
    };
    let training = json!({
        "seed": opts.seed,
        "batch": opts.batch,
        "lr": opts.lr,
        "weight_decay": opts.weight_decay,
        "init": opts.init.as_ref().map(|p| p.display().to_string()),
        "data": opts.data.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "report": report,
    });
    save(&opts.out, &policy, training)?;
    Ok(report)
}
