//! DynaPerturb: task-relevant, plausible, recoverable perturbations as scheduled systems.
