//! Integration tests for teleop live in tests/tests/.
