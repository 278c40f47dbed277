//! Identifiers shared by every layer of the core.

/// Index of an object inside its episode (the order of the episode's members).
pub type ObjId = u16;
