"""Scale-out on Ray (the ``ray`` extra): Tune sweeps of the trainer, RLlib training and its agents' safe export."""
