//! DynaGuard: privileged review of planner proposals (prevention and reflection).
