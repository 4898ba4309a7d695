//! The browser review of candidates (issue 8). Being built.
