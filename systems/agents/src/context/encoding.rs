//! How a context JSON is written into a request's text: the encoding (compact or as built)
//! and the key order of [`layout_rank`].

use serde_json::Value;

/// How a context JSON is written into a request's text.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContextEncoding {
    /// The context JSON as built (`serde_json::to_string`).
    Full,
    /// The same information in fewer tokens ([`compact_context`]).
    #[default]
    Compact,
}

impl ContextEncoding {
    pub fn is_compact(&self) -> bool {
        *self == Self::Compact
    }
}

impl std::str::FromStr for ContextEncoding {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "compact" => Ok(Self::Compact),
            other => Err(format!(
                "unknown context encoding `{other}` (expected compact or full)"
            )),
        }
    }
}

pub use super::layout::layout_rank;
use super::layout::{order_by_recency, write_in_layout};

/// The first line of a planner request's user text; the context JSON follows it.
pub const CONTEXT_HEADER: &str = "Current task context JSON:";

/// The user text of a planner request: [`CONTEXT_HEADER`], a newline, the context JSON in
/// `encoding`, its keys in [`layout_rank`] order (see there).
pub fn request_text(ctx: &Value, encoding: ContextEncoding) -> String {
    let mut body = String::with_capacity(4096);
    let mut v = match encoding {
        ContextEncoding::Full => ctx.clone(),
        ContextEncoding::Compact => compact_context(ctx),
    };
    order_by_recency(&mut v);
    write_in_layout(&v, &mut body);
    format!("{CONTEXT_HEADER}\n{body}")
}

pub use super::compact::compact_context;
