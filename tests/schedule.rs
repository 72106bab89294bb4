//! Schedule shape: ambiguity-free, custom systems, plugin driving.
