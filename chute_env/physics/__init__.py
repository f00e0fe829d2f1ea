"""Compiled pure functions of (state, inputs, params) in float64 SI units.

Nothing here imports gymnasium or draws random numbers; the env layer owns those.
"""
