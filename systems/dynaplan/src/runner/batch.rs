//! Where a run stands: its episodes in result order, how many are alive, the grounded ones
//! waiting to be spawned, and the results so far.

use super::*;
use std::collections::{HashMap, VecDeque};

/// The episodes of a run on their way through the world (at most `batch` alive at once).
pub(super) struct Batch {
    /// Episode indices in result order.
    order: Vec<u64>,
    /// The result slot of each episode index.
    slot: HashMap<u64, usize>,
    results: Vec<Option<EpisodeResult>>,
    /// Most episodes alive at once.
    batch: usize,
    /// The next episode of `order` to spawn.
    next: usize,
    /// Episodes alive in the world.
    pub(super) live: usize,
    /// Episodes prepared (grounded) ahead of spawning, in index order.
    prepared: VecDeque<Result<EpisodeSpawn, GroundError>>,
}

impl Batch {
    pub(super) fn new(cfg: &RunConfig) -> Self {
        let order: Vec<u64> = cfg
            .only
            .clone()
            .unwrap_or_else(|| (0..cfg.episodes as u64).collect());
        let slot = order.iter().enumerate().map(|(i, &e)| (e, i)).collect();
        let n = order.len();
        Self {
            batch: if cfg.batch == 0 { n } else { cfg.batch },
            results: vec![None; n],
            order,
            slot,
            next: 0,
            live: 0,
            prepared: VecDeque::new(),
        }
    }

    /// Spawn episodes until `batch` are alive or none is left. An episode that cannot be
    /// grounded is recorded and reported like any finished one, and the run goes on. A
    /// spawned episode gets the run's components from the kit's observer
    /// ([`crate::assembly`]).
    pub(super) fn spawn(
        &mut self,
        app: &mut App,
        lib: &Library,
        cfg: &RunConfig,
        combos: &[usize],
        pool: &rayon::ThreadPool,
        on_done: &mut impl FnMut(&EpisodeResult),
    ) {
        let n = self.order.len();
        while self.live < self.batch && self.next < n {
            if self.prepared.is_empty() {
                // Grounding is a pure function of (library, seed, index), so the episodes about
                // to start are prepared in parallel; they are spawned one by one, in order.
                let k = (self.batch - self.live).min(n - self.next);
                let idx = &self.order[self.next..self.next + k];
                self.prepared.extend(pool.install(|| {
                    use rayon::prelude::*;
                    idx.par_iter()
                        .map(|&i| prepare_episode_with(lib, combos, cfg.seed, i, &cfg.variation))
                        .collect::<Vec<_>>()
                }));
            }
            let index = self.order[self.next];
            self.next += 1;
            match self.prepared.pop_front().expect("prepared above") {
                Ok(spawn) => {
                    spawn_episode(app.world_mut(), spawn);
                    self.live += 1;
                }
                Err(err) => {
                    let ci = combos[(index as usize) % combos.len()];
                    let r = ungroundable(lib, cfg, index, ci, &err);
                    if cfg.record.is_some() {
                        dynaplan_record::episode_finished(app.world_mut(), &r.traj);
                    }
                    on_done(&r);
                    self.results[self.slot[&index]] = Some(r);
                }
            }
        }
    }

    /// An episode that ended in the world: reported, and kept (without its context images
    /// when they are streamed).
    pub(super) fn finish(
        &mut self,
        mut r: EpisodeResult,
        cfg: &RunConfig,
        on_done: &mut impl FnMut(&EpisodeResult),
    ) {
        self.live -= 1;
        on_done(&r);
        if cfg.stream_images {
            for c in &mut r.contexts {
                c.semantic_map = None;
                c.egocentric = None;
            }
        }
        let i = self.slot[&r.episode];
        self.results[i] = Some(r);
    }

    /// The results in episode order.
    pub(super) fn into_results(self) -> Vec<EpisodeResult> {
        self.results
            .into_iter()
            .map(|r| r.expect("every episode ran"))
            .collect()
    }
}
