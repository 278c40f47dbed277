//! Which steps `execution_history_tail` shows in detail ([`HistoryWindow`]).

use dynaplan_core::episode::StepRecord;

/// Which steps of the history `execution_history_tail` shows in detail (with message and
/// rationale); the first-person frames are always those of the last K steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HistoryWindow {
    /// The last K steps (the paper's window): it moves every step, so every request differs
    /// from the one before from the tail's first entry on.
    Sliding,
    /// At least the last K steps and at most 2K-1: the window's start moves K steps at a time
    /// (after K, 2K, ... steps), so within a block consecutive requests differ only by the
    /// newest entry and a model server reuses the prompt cache of everything before it.
    #[default]
    Stepped,
}

impl HistoryWindow {
    /// The steps of `log` the tail shows, oldest first.
    pub fn tail<'a>(&self, log: &'a [StepRecord], k: usize) -> &'a [StepRecord] {
        &log[self.start(log.len(), k)..]
    }

    /// Where the tail of a history of `n` steps starts (an index into the history).
    pub fn start(&self, n: usize, k: usize) -> usize {
        match self {
            Self::Sliding => n.saturating_sub(k),
            // The block of K the window starts in: 0 for the first 2K-1 steps, then K, ...
            Self::Stepped if k == 0 => n,
            Self::Stepped => n.saturating_sub(k) / k * k,
        }
    }

    /// A run spec recorded before the field existed ran with the sliding window.
    pub fn recorded_default() -> Self {
        Self::Sliding
    }

    /// Both windows.
    pub const ALL: [HistoryWindow; 2] = [Self::Sliding, Self::Stepped];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Sliding => "sliding",
            Self::Stepped => "stepped",
        }
    }
}

impl std::str::FromStr for HistoryWindow {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|w| w.name() == s)
            .ok_or_else(|| format!("unknown history window `{s}` (expected stepped or sliding)"))
    }
}

#[cfg(test)]
mod tests {
    use super::HistoryWindow;

    /// The step numbers (1-based) the tail of an `n`-step history shows, with K = 5.
    fn steps(w: HistoryWindow, n: u32) -> Vec<u32> {
        (w.start(n as usize, 5) as u32 + 1..=n).collect()
    }

    #[test]
    fn the_stepped_window_holds_k_to_2k_minus_1_steps_and_moves_k_at_a_time() {
        use HistoryWindow::*;
        assert_eq!(steps(Stepped, 3), vec![1, 2, 3]);
        assert_eq!(steps(Stepped, 5), vec![1, 2, 3, 4, 5]);
        assert_eq!(steps(Stepped, 9), (1..=9).collect::<Vec<_>>());
        assert_eq!(steps(Stepped, 10), (6..=10).collect::<Vec<_>>());
        assert_eq!(steps(Stepped, 14), (6..=14).collect::<Vec<_>>());
        assert_eq!(steps(Stepped, 15), (11..=15).collect::<Vec<_>>());
        for n in 0..40 {
            let s = steps(Stepped, n);
            let last: Vec<u32> = steps(Sliding, n);
            assert!(s.ends_with(&last), "{n}: the last K are always shown");
            assert!(s.len() < 10, "{n}: at most 2K-1");
            // Within a block the next tail only appends.
            let next = steps(Stepped, n + 1);
            assert!(next.starts_with(&s) || next.len() == 5, "{n}");
        }
        assert_eq!(steps(Sliding, 9), vec![5, 6, 7, 8, 9]);
    }
}
