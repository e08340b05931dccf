"""What a learned agent puts between itself and the env, the same in training and evaluation: the decision
interval and observation stack, the onboard target tracker, the residual on a baseline."""
