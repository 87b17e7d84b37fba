"""Tests of grainshear.analysis: ensemble statistics and the finite-size-scaling fit."""
