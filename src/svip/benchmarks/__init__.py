"""Benchmarks that print figures (run with `svip bench NAME`); nothing here asserts speed."""
