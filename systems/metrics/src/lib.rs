//! Episode metrics (SPEC §6), paired comparisons and reports.
