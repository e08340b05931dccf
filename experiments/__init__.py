"""Experiment scripts over the library: the paper reproduction, the estimation study, the headroom and wind studies."""
