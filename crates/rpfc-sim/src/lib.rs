//! rpfc-sim
