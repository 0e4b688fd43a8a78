"""Shared math of sb3_robust: one concept per module."""
