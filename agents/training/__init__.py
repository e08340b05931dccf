"""Training: run folders, the training env stacks, callbacks, the ``train`` entry and its learning curves."""
