"""The paper's experiments (sweeps over maps, planners and seeds) and their summary tables."""
