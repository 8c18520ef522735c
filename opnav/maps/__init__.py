"""Readers for published map benchmarks (MovingAI grid maps and scenarios)."""
