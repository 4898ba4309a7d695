//! Live AR collection (issue 10). Being built.
