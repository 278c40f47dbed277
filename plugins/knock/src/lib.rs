//! Example perturbation plugin (being written).
