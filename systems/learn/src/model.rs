//! The policy: a small pre-LayerNorm transformer encoder over the context tokens of
//! [`crate::features`], a primitive head on the `CLS` token and, per argument position, a
//! pointer head scoring the `object_list` tokens (conditioned on the primitive).
//!
//! A checkpoint folder holds `model.safetensors` (f32 tensors by name), `config.json`
//! ([`ModelConfig`] plus training facts) and `vocab.json` ([`Vocab`]).

use crate::LearnError;
use crate::features::{self, Encoded, MAX_WORDS, NUM_FLAGS, kind};
use candle_core::{D, DType, Device, Tensor};
use dynaplan_core::rng::Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Largest `object_list` index with its own slot embedding (later entries share slot 0).
pub const MAX_SLOTS: usize = 64;
/// Argument positions with a pointer head.
pub const MAX_ARGS: usize = 2;

/// The primitives of the planner prompt with their argument counts (plugins add more through
/// the training data).
pub const PRIMITIVES: &[(&str, usize)] = &[
    ("GRASP", 1),
    ("PLACE_ON_TOP", 2),
    ("PLACE_INSIDE", 2),
    ("NAVIGATE_TO", 1),
    ("RELEASE", 0),
    ("OPEN", 1),
    ("CLOSE", 1),
    ("TOGGLE_ON", 1),
    ("TOGGLE_OFF", 1),
    ("WAIT", 0),
    ("WAIT_FOR_COOKED", 1),
    ("WAIT_FOR_WASHED", 1),
    ("WAIT_FOR_FROZEN", 1),
    ("WIPE", 2),
    ("CUT", 1),
    ("SOAK_UNDER", 2),
    ("SOAK_INSIDE", 2),
    ("FILL_WITH", 2),
    ("POUR_INTO", 2),
    ("SPREAD", 2),
    ("DONE", 0),
];

/// Sizes of the network (stored in `config.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub d_model: usize,
    pub heads: usize,
    pub layers: usize,
    pub d_ff: usize,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            d_model: 64,
            heads: 4,
            layers: 2,
            d_ff: 128,
        }
    }
}

/// Words and primitives of a model, with each primitive's argument count.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vocab {
    /// Row 0 is padding, row 1 unknown words.
    pub words: Vec<String>,
    pub primitives: Vec<String>,
    /// Arguments per primitive (as the prompt fixes them; unlisted ones as seen in training).
    pub arity: BTreeMap<String, usize>,
}

impl Vocab {
    /// The base vocabulary: padding, unknown, and the prompt's primitives.
    pub fn base() -> Self {
        Self {
            words: vec!["<pad>".into(), "<unk>".into()],
            primitives: PRIMITIVES.iter().map(|(p, _)| p.to_string()).collect(),
            arity: PRIMITIVES
                .iter()
                .map(|(p, a)| (p.to_string(), *a))
                .collect(),
        }
    }

    /// Add words (sorted, after the existing ones) and primitives seen in training.
    pub fn extend(&mut self, words: impl IntoIterator<Item = String>, prims: &[(String, usize)]) {
        let have: std::collections::BTreeSet<String> = self.words.iter().cloned().collect();
        let new: std::collections::BTreeSet<String> =
            words.into_iter().filter(|w| !have.contains(w)).collect();
        self.words.extend(new);
        for (p, a) in prims {
            if !self.primitives.contains(p) {
                self.primitives.push(p.clone());
            }
            self.arity.entry(p.clone()).or_insert(*a);
        }
    }
}

/// Parameter names and shapes of a configuration.
pub fn param_shapes(cfg: &ModelConfig, vocab: &Vocab) -> Vec<(String, Vec<usize>)> {
    let d = cfg.d_model;
    let v = vocab.words.len();
    let p = vocab.primitives.len();
    let mut s = vec![
        ("embed.words".to_string(), vec![v, d]),
        ("embed.kinds".into(), vec![kind::COUNT, d]),
        ("embed.slot_a".into(), vec![MAX_SLOTS + 1, d]),
        ("embed.slot_b".into(), vec![MAX_SLOTS + 1, d]),
        ("embed.flags".into(), vec![NUM_FLAGS, d]),
    ];
    for l in 0..cfg.layers {
        for (n, sh) in [
            ("ln1.g", vec![d]),
            ("ln1.b", vec![d]),
            ("attn.q", vec![d, d]),
            ("attn.k", vec![d, d]),
            ("attn.v", vec![d, d]),
            ("attn.o", vec![d, d]),
            ("ln2.g", vec![d]),
            ("ln2.b", vec![d]),
            ("ff.w1", vec![d, cfg.d_ff]),
            ("ff.b1", vec![cfg.d_ff]),
            ("ff.w2", vec![cfg.d_ff, d]),
            ("ff.b2", vec![d]),
        ] {
            s.push((format!("layer{l}.{n}"), sh));
        }
    }
    s.push(("final.g".into(), vec![d]));
    s.push(("final.b".into(), vec![d]));
    s.push(("head.prim.w".into(), vec![d, p]));
    s.push(("head.prim.b".into(), vec![p]));
    s.push(("head.prim_embed".into(), vec![p, d]));
    for j in 0..MAX_ARGS {
        s.push((format!("head.arg{j}.q"), vec![d, d]));
        s.push((format!("head.arg{j}.k"), vec![d, d]));
    }
    s
}

/// Seeded initial values of one parameter (row `from_row` onwards, for grown tables).
pub fn init_values(name: &str, shape: &[usize], rng: &mut Rng) -> Vec<f32> {
    let n: usize = shape.iter().product();
    let ends = |s: &str| name.ends_with(s);
    if ends(".g") {
        return vec![1.0; n];
    }
    if ends(".b") || ends(".b1") || ends(".b2") || name == "head.prim.b" {
        return vec![0.0; n];
    }
    // Uniform with the standard deviation wanted: 0.02 for embeddings, Xavier for matrices.
    let std = if name.starts_with("embed.") || name == "head.prim_embed" {
        0.02
    } else {
        let (fi, fo) = (shape[0] as f32, *shape.last().unwrap_or(&1) as f32);
        (2.0 / (fi + fo)).sqrt()
    };
    let a = std * 3f32.sqrt();
    (0..n).map(|_| (rng.f32() * 2.0 - 1.0) * a).collect()
}

/// Tensors by name (plain for inference, variables while training).
pub type Params = BTreeMap<String, Tensor>;

/// One batch as tensors.
pub struct Batch {
    pub b: usize,
    pub t: usize,
    pub o: usize,
    word_ids: Tensor,
    word_w: Tensor,
    kinds: Tensor,
    slot_a: Tensor,
    slot_b: Tensor,
    flags: Tensor,
    key_mask: Tensor,
    pub obj_mask: Tensor,
}

fn tensor_err(e: candle_core::Error) -> LearnError {
    LearnError::Model(e.to_string())
}

impl Batch {
    /// Pad a set of encoded contexts into one batch.
    pub fn new(items: &[&Encoded], vocab: &HashMap<String, u32>) -> Result<Self, LearnError> {
        let b = items.len();
        let t = items
            .iter()
            .map(|e| e.tokens.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let o = items
            .iter()
            .map(|e| e.objects.len())
            .max()
            .unwrap_or(0)
            .max(1);
        let mut word_ids = vec![0u32; b * t * MAX_WORDS];
        let mut word_w = vec![0f32; b * t * MAX_WORDS];
        let mut kinds = vec![0u32; b * t];
        let mut slot_a = vec![0u32; b * t];
        let mut slot_b = vec![0u32; b * t];
        let mut flags = vec![0f32; b * t * NUM_FLAGS];
        let mut key_mask = vec![-1e9f32; b * t];
        let mut obj_mask = vec![-1e9f32; b * o];
        let clip = |s: u32| if s as usize > MAX_SLOTS { 0 } else { s };
        for (i, e) in items.iter().enumerate() {
            for (j, tok) in e.tokens.iter().enumerate() {
                let at = i * t + j;
                key_mask[at] = 0.0;
                kinds[at] = tok.kind;
                slot_a[at] = clip(tok.slots[0]);
                slot_b[at] = clip(tok.slots[1]);
                let n = tok.words.len().min(MAX_WORDS);
                for (k, w) in tok.words.iter().take(MAX_WORDS).enumerate() {
                    word_ids[at * MAX_WORDS + k] = vocab.get(w).copied().unwrap_or(1);
                    word_w[at * MAX_WORDS + k] = 1.0 / n as f32;
                }
                flags[at * NUM_FLAGS..(at + 1) * NUM_FLAGS].copy_from_slice(&tok.flags);
            }
            for k in 0..e.objects.len() {
                obj_mask[i * o + k] = 0.0;
            }
        }
        let dev = &Device::Cpu;
        let f = |v: Vec<f32>, s: &[usize]| Tensor::from_vec(v, s, dev).map_err(tensor_err);
        let u = |v: Vec<u32>| Tensor::from_vec(v.clone(), v.len(), dev).map_err(tensor_err);
        Ok(Self {
            b,
            t,
            o,
            word_ids: u(word_ids)?,
            word_w: f(word_w, &[b * t, MAX_WORDS, 1])?,
            kinds: u(kinds)?,
            slot_a: u(slot_a)?,
            slot_b: u(slot_b)?,
            flags: f(flags, &[b * t, NUM_FLAGS])?,
            key_mask: f(key_mask, &[b, 1, 1, t])?,
            obj_mask: f(obj_mask, &[b, o])?,
        })
    }
}

fn layer_norm(x: &Tensor, g: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let mean = x.mean_keepdim(D::Minus1)?;
    let c = x.broadcast_sub(&mean)?;
    let var = c.sqr()?.mean_keepdim(D::Minus1)?;
    let n = c.broadcast_div(&(var + 1e-5)?.sqrt()?)?;
    n.broadcast_mul(g)?.broadcast_add(b)
}

/// Encoder output: the `CLS` state `[B, d]` and the object states `[B, O, d]`.
pub struct Encodings {
    pub cls: Tensor,
    pub objs: Tensor,
}

/// Run the encoder on a batch.
pub fn encode(p: &Params, cfg: &ModelConfig, batch: &Batch) -> candle_core::Result<Encodings> {
    let g = |n: &str| p.get(n).expect("parameter present");
    let (b, t, d) = (batch.b, batch.t, cfg.d_model);
    let words = g("embed.words")
        .index_select(&batch.word_ids, 0)?
        .reshape((b * t, MAX_WORDS, d))?
        .broadcast_mul(&batch.word_w)?
        .sum(1)?;
    let x = (words
        + g("embed.kinds").index_select(&batch.kinds, 0)?
        + g("embed.slot_a").index_select(&batch.slot_a, 0)?
        + g("embed.slot_b").index_select(&batch.slot_b, 0)?
        + batch.flags.matmul(g("embed.flags"))?)?;
    let mut x = x.reshape((b, t, d))?;
    let h = cfg.heads;
    let dh = d / h;
    let scale = 1.0 / (dh as f64).sqrt();
    for l in 0..cfg.layers {
        let w = |n: &str| g(&format!("layer{l}.{n}"));
        let y = layer_norm(&x, w("ln1.g"), w("ln1.b"))?;
        let split = |m: &Tensor| -> candle_core::Result<Tensor> {
            y.broadcast_matmul(m)?
                .reshape((b, t, h, dh))?
                .transpose(1, 2)?
                .contiguous()
        };
        let q = split(w("attn.q"))?;
        let k = split(w("attn.k"))?;
        let v = split(w("attn.v"))?;
        let att = (q.matmul(&k.t()?.contiguous()?)? * scale)?.broadcast_add(&batch.key_mask)?;
        let att = candle_nn::ops::softmax(&att, D::Minus1)?;
        let o = att
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, t, d))?
            .broadcast_matmul(w("attn.o"))?;
        x = (x + o)?;
        let y = layer_norm(&x, w("ln2.g"), w("ln2.b"))?;
        let f = y
            .broadcast_matmul(w("ff.w1"))?
            .broadcast_add(w("ff.b1"))?
            .relu()?
            .broadcast_matmul(w("ff.w2"))?
            .broadcast_add(w("ff.b2"))?;
        x = (x + f)?;
    }
    let x = layer_norm(&x, g("final.g"), g("final.b"))?;
    let cls = x.narrow(1, 0, 1)?.squeeze(1)?;
    let objs = if t > 1 {
        let n = batch.o.min(t - 1);
        let objs = x.narrow(1, 1, n)?;
        if n < batch.o {
            // Contexts whose objects outnumber their tokens cannot occur (every object has a
            // token); pad defensively.
            let pad = Tensor::zeros((b, batch.o - n, d), DType::F32, x.device())?;
            Tensor::cat(&[&objs, &pad], 1)?
        } else {
            objs
        }
    } else {
        Tensor::zeros((b, batch.o, d), DType::F32, x.device())?
    };
    Ok(Encodings { cls, objs })
}

/// Primitive logits `[B, P]`.
pub fn prim_logits(p: &Params, e: &Encodings) -> candle_core::Result<Tensor> {
    e.cls
        .matmul(&p["head.prim.w"])?
        .broadcast_add(&p["head.prim.b"])
}

/// Pointer scores `[B, O]` of argument `j` given the primitives `prims` (`[B]` u32), masked to
/// the objects each context has.
pub fn arg_scores(
    p: &Params,
    cfg: &ModelConfig,
    e: &Encodings,
    batch: &Batch,
    j: usize,
    prims: &Tensor,
) -> candle_core::Result<Tensor> {
    let q = (&e.cls + p["head.prim_embed"].index_select(prims, 0)?)?
        .matmul(&p[&format!("head.arg{j}.q")])?;
    let k = e.objs.broadcast_matmul(&p[&format!("head.arg{j}.k")])?;
    let s = k.matmul(&q.unsqueeze(2)?)?.squeeze(2)?;
    (s * (1.0 / (cfg.d_model as f64).sqrt()))?.broadcast_add(&batch.obj_mask)
}

/// A loaded checkpoint, ready to decide.
pub struct Policy {
    pub cfg: ModelConfig,
    pub vocab: Vocab,
    pub params: Params,
    index: HashMap<String, u32>,
    /// Model name (the checkpoint's `name` in config.json).
    pub name: String,
}

/// What the policy chose, with its probabilities.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    pub primitive: String,
    pub args: Vec<String>,
    pub p_primitive: f32,
    pub p_args: Vec<f32>,
}

impl Decision {
    /// The reply a model gives: canonical JSON `{"primitive","args","confidence","rationale"}`.
    pub fn reply_json(&self) -> String {
        let conf = self.p_args.iter().fold(self.p_primitive, |a, b| a * b) as f64;
        let mut why = format!(
            "policy head: {} (p={:.2})",
            self.primitive, self.p_primitive
        );
        for (a, p) in self.args.iter().zip(&self.p_args) {
            why.push_str(&format!("; {a} (p={p:.2})"));
        }
        serde_json::to_string(&serde_json::json!({
            "primitive": self.primitive,
            "args": self.args,
            "confidence": (conf * 100.0).round() / 100.0,
            "rationale": why,
        }))
        .expect("json")
    }
}

fn argmax(v: &[f32]) -> (usize, f32) {
    // Softmax probabilities; the first maximum wins ties.
    let m = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let z: f32 = v.iter().map(|x| (x - m).exp()).sum();
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    (best, (v[best] - m).exp() / z)
}

impl Policy {
    pub fn from_parts(cfg: ModelConfig, vocab: Vocab, params: Params, name: String) -> Self {
        let index = vocab
            .words
            .iter()
            .enumerate()
            .map(|(i, w)| (w.clone(), i as u32))
            .collect();
        Self {
            cfg,
            vocab,
            params,
            index,
            name,
        }
    }

    pub fn word_index(&self) -> &HashMap<String, u32> {
        &self.index
    }

    /// Load `DIR/{config.json, vocab.json, model.safetensors}`.
    pub fn load(dir: &Path) -> Result<Self, LearnError> {
        let cfgv: serde_json::Value = read_json(&dir.join("config.json"))?;
        let cfg: ModelConfig = serde_json::from_value(cfgv["model"].clone()).map_err(|e| {
            LearnError::Input(format!(
                "{}: `model` is not a model configuration ({e})",
                dir.join("config.json").display()
            ))
        })?;
        let vocab: Vocab =
            serde_json::from_value(read_json(&dir.join("vocab.json"))?).map_err(|e| {
                LearnError::Input(format!(
                    "{}: not a vocabulary ({e})",
                    dir.join("vocab.json").display()
                ))
            })?;
        let path = dir.join("model.safetensors");
        let tensors = candle_core::safetensors::load(&path, &Device::Cpu)
            .map_err(|e| LearnError::Input(format!("{}: {e}", path.display())))?;
        check_config(&cfg, &vocab, &tensors).map_err(|m| {
            LearnError::Input(format!("{}: {m}", dir.join("config.json").display()))
        })?;
        let mut params = Params::new();
        for (name, shape) in param_shapes(&cfg, &vocab) {
            let t = tensors.get(&name).ok_or_else(|| {
                LearnError::Input(format!("{}: tensor `{name}` is missing", path.display()))
            })?;
            check_values(t).map_err(|m| {
                LearnError::Input(format!("{}: tensor `{name}` {m}", path.display()))
            })?;
            if t.dims() != shape.as_slice() {
                return Err(LearnError::Input(format!(
                    "{}: tensor `{name}` has shape {:?}, config and vocabulary want {shape:?}",
                    path.display(),
                    t.dims()
                )));
            }
            params.insert(name, t.clone());
        }
        let name = cfgv["name"]
            .as_str()
            .map(str::to_string)
            .unwrap_or_else(|| {
                dir.file_name()
                    .map_or("dynaplanner".into(), |n| n.to_string_lossy().into_owned())
            });
        Ok(Self::from_parts(cfg, vocab, params, name))
    }

    /// Choose the next action for one context.
    pub fn decide(&self, ctx: &serde_json::Value) -> Result<Decision, LearnError> {
        let enc = features::encode_bounded(ctx).map_err(LearnError::TooLarge)?;
        let batch = Batch::new(&[&enc], &self.index)?;
        let e = encode(&self.params, &self.cfg, &batch).map_err(tensor_err)?;
        let logits = prim_logits(&self.params, &e)
            .and_then(|t| t.squeeze(0)?.to_vec1::<f32>())
            .map_err(tensor_err)?;
        let (pi, pp) = argmax(&logits);
        let primitive = self.vocab.primitives[pi].clone();
        let arity = self.vocab.arity.get(&primitive).copied().unwrap_or(0);
        let mut args = vec![];
        let mut p_args = vec![];
        if !enc.objects.is_empty() {
            let prims = Tensor::new(&[pi as u32], &Device::Cpu).map_err(tensor_err)?;
            for j in 0..arity.min(MAX_ARGS) {
                let mut s = arg_scores(&self.params, &self.cfg, &e, &batch, j, &prims)
                    .and_then(|t| t.squeeze(0)?.to_vec1::<f32>())
                    .map_err(tensor_err)?;
                // No object twice in one action.
                for a in &args {
                    if let Some(k) = enc.objects.iter().position(|o| o == a) {
                        s[k] = -1e9;
                    }
                }
                let (k, p) = argmax(&s[..enc.objects.len()]);
                args.push(enc.objects[k].clone());
                p_args.push(p);
            }
        }
        Ok(Decision {
            primitive,
            args,
            p_primitive: pp,
            p_args,
        })
    }

    /// The reply text for a user turn as the `openai` planner sends it (the context JSON after
    /// `Current task context JSON:`). Used in-process and by the server alike.
    pub fn reply_to_user_text(&self, text: &str) -> Result<String, LearnError> {
        let ctx = crate::data::context_from_text(text).ok_or_else(|| {
            LearnError::Input("the user message holds no context JSON object".into())
        })?;
        self.reply_to_context(&ctx)
    }

    /// The reply JSON for a context (a context over the size bounds is an input error).
    pub fn reply_to_context(&self, ctx: &serde_json::Value) -> Result<String, LearnError> {
        Ok(self.decide(ctx)?.reply_json())
    }
}

pub(crate) fn read_json(path: &Path) -> Result<serde_json::Value, LearnError> {
    let t = std::fs::read_to_string(path).map_err(|e| LearnError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&t)
        .map_err(|e| LearnError::Input(format!("{}: invalid JSON ({e})", path.display())))
}

/// A checkpoint's configuration checked against itself and its tensors before anything is
/// allocated: sizes that divide, a non-empty vocabulary, and no more layers than the file holds.
fn check_config(
    cfg: &ModelConfig,
    vocab: &Vocab,
    tensors: &HashMap<String, Tensor>,
) -> Result<(), String> {
    if cfg.heads == 0 || cfg.d_model == 0 || !cfg.d_model.is_multiple_of(cfg.heads) {
        return Err(format!(
            "`model.d_model` {} must be a positive multiple of `model.heads` {}",
            cfg.d_model, cfg.heads
        ));
    }
    if cfg.d_ff == 0 {
        return Err("`model.d_ff` must be at least 1".into());
    }
    if vocab.primitives.is_empty() || vocab.words.is_empty() {
        return Err("the vocabulary has no primitives or no words".into());
    }
    let held = (0..)
        .take_while(|l| tensors.contains_key(&format!("layer{l}.ln1.g")))
        .count();
    if cfg.layers > held {
        return Err(format!(
            "`model.layers` is {}, but model.safetensors holds {held} layers (no `layer{held}.ln1.g`)",
            cfg.layers
        ));
    }
    Ok(())
}

/// A tensor of the checkpoint holds finite 32-bit floats.
fn check_values(t: &Tensor) -> Result<(), String> {
    if t.dtype() != candle_core::DType::F32 {
        return Err(format!("is {:?}, expected F32", t.dtype()));
    }
    let bad = t
        .flatten_all()
        .and_then(|v| v.to_vec1::<f32>())
        .map_err(|e| e.to_string())?
        .into_iter()
        .filter(|x| !x.is_finite())
        .count();
    if bad > 0 {
        return Err(format!("holds {bad} non-finite values (NaN or infinite)"));
    }
    Ok(())
}
