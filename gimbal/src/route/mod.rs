//! Orchard route planner (battery- and wind-aware).
